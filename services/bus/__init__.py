"""The bus: Zenoh sessions with safe defaults, typed and validated publishers/subscribers,
liveliness tokens and heartbeats (design brief §3). Every service talks through ``Node``."""
