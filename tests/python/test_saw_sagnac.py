"""`rfog saw` against the Sagnac relation computed here, independently of the Rust code.

Δf = D·Ω/(n·λ) (DESIGN §2); a single-modulator drive sets f_saw = Δf, push-pull f_saw = Δf/2.
The paper's Table 1 gives 8.16 kHz per 10 °/s at 13.68 Vpp (= 2·Vπ).
"""

import json
import math
import tomllib

from conftest import REPO

PAPER = REPO / "examples" / "paper.toml"


def sagnac_split_hz(rate_deg_s: float) -> float:
    with open(PAPER, "rb") as f:
        cfg = tomllib.load(f)
    coil = cfg["coil"]
    diameter_m = coil["diameter_m"]
    index = coil["group_index"]
    wavelength_m = coil["wavelength_nm"] * 1e-9
    return diameter_m * math.radians(rate_deg_s) / (index * wavelength_m)


def saw_rows(run_rfog, *extra: str) -> list[dict]:
    done = run_rfog("saw", "-c", str(PAPER), "--rates", "10,-30,50", "--format", "json", *extra)
    return json.loads(done.stdout)["rows"]


def test_single_drive_is_the_sagnac_split_and_table_1(run_rfog):
    rows = saw_rows(run_rfog)
    for row, rate in zip(rows, (10.0, -30.0, 50.0)):
        assert math.isclose(row["frequency_hz"], abs(sagnac_split_hz(rate)), rel_tol=1e-9)
        assert row["ramp"] == ("rising" if rate > 0 else "falling")
        assert math.isclose(row["amplitude_vpp"], 13.68, rel_tol=1e-12)
    # Table 1: 8.16 kHz per 10 deg/s, to the table's three digits.
    assert abs(rows[0]["frequency_hz"] - 8160.0) < 5.0


def test_push_pull_halves_the_frequency(run_rfog):
    single = saw_rows(run_rfog)
    push_pull = saw_rows(run_rfog, "--set", "modulator.drive=push_pull")
    for s, p in zip(single, push_pull):
        assert math.isclose(p["frequency_hz"], s["frequency_hz"] / 2.0, rel_tol=1e-12)
