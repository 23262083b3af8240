"""``cns bench student`` as users run it: every layout and thread count measured, the speed-ups over the default
layout consistent with the rates. Speed itself is not asserted here (the benchmark measures it)."""

from __future__ import annotations

import json

import pytest

from tests.test_cli import cns

pytestmark = pytest.mark.service  # a subprocess


def test_bench_student_reports_both_layouts_on_one_and_two_threads() -> None:
    out = cns("bench", "student", "--json", "--seconds", "0.4", "--batch-size", "16")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    cases = {f"{layout}_threads{n}" for layout in ("contiguous", "channels_last") for n in (1, 2)}
    assert set(r["updates_per_s"]) == cases == set(r["speedup_over_contiguous_threads1"]) and r["batch_size"] == 16
    base = r["updates_per_s"]["contiguous_threads1"]
    for case, rate in r["updates_per_s"].items():
        assert rate > 0 and r["speedup_over_contiguous_threads1"][case] == pytest.approx(rate / base, abs=2e-3)


def test_bench_student_refuses_a_bad_argument_in_one_line() -> None:
    out = cns("bench", "student", "--seconds", "0")
    assert out.returncode != 0 and len(out.stderr.strip().splitlines()) == 1, out.stderr
