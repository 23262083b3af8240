"""``cns bench bus`` as users run it: the keys of issue 17 (lockstep vs in process, the realtime loop's jitter).
Speed itself is not asserted here (benchmarks measure it); only that the numbers exist and hang together."""

from __future__ import annotations

import json

import pytest

from tests.test_cli import cns

pytestmark = pytest.mark.stack


def test_bench_bus_reports_lockstep_vs_inprocess_and_the_realtime_jitter() -> None:
    out = cns("bench", "bus", "--json", "--round-trips", "50", "--ticks", "240")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert {"ratio_p50", "lockstep_rtf", "hop_rtt_us", "service_hop_rtt_us"} <= set(r)  # the keys kept
    assert r["inprocess_rtf"] > 0 and r["lockstep_rtf"] > 0
    assert r["lockstep_vs_inprocess"] == pytest.approx(r["lockstep_rtf"] / r["inprocess_rtf"], rel=2e-2)
    out = cns("bench", "bus", "--json", "--clock", "realtime", "--seconds", "3")
    assert out.returncode == 0, out.stderr
    j = json.loads(out.stdout)
    assert j["services"] == ["sim", "camera", "cpg", "mid", "high"] and j["periods"] >= 100
    p = j["tick_period_ms"]
    assert 0 < p["p50"] <= p["p99"] <= p["max"]
