"""``zmp-analyze paper``: the page of the paper's figures and its claim tables.

The page is built once for the module (it simulates and analyses several runs)
through the CLI, as a user would run it.
"""

import html
import json
import math
import re

import numpy as np
import pytest

from zmp_analysis.cli.app import main

FIGURES = (7, 8, 9, 10, 12, 13, 14, 15, 18)

# The paper's plant (Section 4.2) and compensator (Eq. 8), typed in from the paper.
J_KGM2, M_KG, H_M, G_M_S2 = 12.8, 41.5, 0.5, 9.81
KC, W1, W2 = -30.0, 2 * math.pi * 0.5, 2 * math.pi * 15.0


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    code = main(["paper", "--out", str(out)])
    text = (out / "paper.html").read_text(encoding="utf-8") if (out / "paper.html").exists() else ""
    data = json.loads((out / "paper.json").read_text(encoding="utf-8")) if (out / "paper.json").exists() else {}
    return {"code": code, "out": out, "html": text, "json": data}


def _figure(data, number):
    (entry,) = [v for v in data["figures"].values() if v["figure"] == number]
    return entry


def test_builds_with_exit_0_and_writes_every_file(page):
    assert page["code"] == 0
    out = page["out"]
    for entry in page["json"]["figures"].values():
        png = out / entry["png"]
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Atomic writes leave no temporaries behind.
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


def test_page_holds_each_figure_with_its_claim_table(page):
    text = page["html"]
    assert sorted(v["figure"] for v in page["json"]["figures"].values()) == list(FIGURES)
    for number in FIGURES:
        section = re.search(rf'<section class="figure" id="[^"]+" data-figure="{number}">(.*?)</section>', text, re.S)
        assert section, f"no section for Fig. {number}"
        body = section.group(1)
        assert f"<h2>Fig. {number} " in body
        assert 'src="data:image/png;base64,' in body
        table = re.search(rf'<table class="claims" data-figure="{number}">(.*?)</table>', body, re.S)
        assert table, f"no claim table under Fig. {number}"
        rows = re.findall(r'<td class="(yes|no)">(agree|disagree)</td>', table.group(1))
        assert len(rows) == len(_figure(page["json"], number)["claims"]) >= 1
        assert all((cls == "yes") == (word == "agree") for cls, word in rows)


def test_page_is_self_contained_with_header_and_verdicts_first(page):
    text = page["html"]
    meta = page["json"]["metadata"]
    # Nothing fetched from the network: no external sources, links or stylesheets.
    assert not re.search(r'(src|href)="(?!data:|#)', text)
    assert "<script" not in text
    assert html.escape(meta["package_version"]) in text
    assert "zmp-analyze paper --out" in text
    verdicts = text.index('id="verdicts"')
    assert verdicts < text.index('<section class="figure"')
    verdict = page["json"]["verdict"]
    assert verdict["agree"] + verdict["disagree"] == verdict["claims"]
    assert f"{verdict['agree']} of {verdict['claims']} claims agree" in text
    assert text[verdicts:text.index('<section class="figure"')].count("<li ") == verdict["claims"]


def test_every_agree_follows_from_its_numbers(page):
    # The verdicts must be computed, never typed in: recompute each from the stored numbers.
    for entry in page["json"]["figures"].values():
        for c in entry["claims"]:
            t, p, tol = c["toolkit_value"], c["paper_value"], c["tolerance"]
            if t is None:
                expected = False
            elif c["test"] == "|toolkit - paper| <= tolerance":
                expected = abs(t - p) <= tol
            elif c["test"] == "toolkit <= tolerance":
                expected = t <= tol
            elif c["test"] == "toolkit >= tolerance":
                expected = t >= tol
            else:
                assert c["test"] == "toolkit == paper"
                expected = t == p
            assert c["agree"] is expected, c["claim"]
            assert c["why"], c["claim"]


def test_plant_numbers_against_the_paper(page):
    fig7 = _figure(page["json"], 7)["numbers"]
    # Reference: the unstable pole sqrt(hMg/J) of Eq. (4) from the paper's J, M, h;
    # only rounding separates the two.
    pole = math.sqrt(H_M * M_KG * G_M_S2 / J_KGM2)
    assert fig7["unstable_pole_rad_s"] == pytest.approx(pole, rel=1e-12)
    assert fig7["corner_hz"] == pytest.approx(pole / (2 * math.pi), rel=1e-12)
    # P(jw) = -jw/(J w^2 + hMg) is exactly -90 deg; 1e-6 deg allows for rounding in the angle.
    assert fig7["phase_max_deviation_from_minus_90_deg"] < 1e-6
    # |P| = w/(J w^2 + hMg): its log slope 1 - 2x^2/(1+x^2), x = w/pole, averaged over the
    # decade x = 0.01..0.1 is within 0.1 dB/dec of +20 (and -20 a decade above).
    assert fig7["gain_slope_low_db_per_decade"] == pytest.approx(20.0, abs=0.1)
    assert fig7["gain_slope_high_db_per_decade"] == pytest.approx(-20.0, abs=0.1)


def test_printed_controller_is_unstable_and_default_stable(page):
    fig9 = _figure(page["json"], 9)["numbers"]
    # Reference: the characteristic polynomial (J s^2 - hMg)(s - w2) w1 + Kc (-w2) s (s + w1)
    # of 1 + P C = 0, multiplied out here from Eqs. (4) and (8).
    char = np.polyadd(
        np.polymul(np.polymul([J_KGM2, 0.0, -H_M * M_KG * G_M_S2], [1.0, -W2]), [W1]),
        np.polymul([KC * -W2, 0.0], [1.0, W1]),
    )
    expected = np.sort_complex(np.roots(char))
    got = np.sort_complex(np.array([complex(re, im) for re, im in fig9["printed"]["closed_loop_poles"]]))
    # Roots of the same cubic; 1e-9 relative covers the root finder's rounding.
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    assert np.max(expected.real) > 0  # the printed gains give an unstable loop
    # Routh-Hurwitz on the cubic: stable iff -Kc > J w1 + hMg/w2 (a hand derivation).
    bound = J_KGM2 * W1 + H_M * M_KG * G_M_S2 / W2
    for key, data in fig9.items():
        kc = _figure(page["json"], 8)["numbers"][key]["kc_Nm_s_rad"]
        assert data["stable"] is (-kc > bound), key
        # Nyquist: stable needs two counter-clockwise encirclements (two open-loop RHP poles).
        assert data["encirclements_ccw"] == (2 if -kc > bound else 0)
    assert fig9["printed"]["time_simulation"]["falls"] is True
    claims = {c["claim"]: c for c in _figure(page["json"], 9)["claims"]}
    assert claims["printed (Kc = -30): the closed loop is stable"]["agree"] is False


def test_steady_turn_lean_and_input(page):
    fig15 = _figure(page["json"], 15)["numbers"]
    # Reference: the lean that balances a steady turn with tau = 0, -atan(v w/g), from the
    # scenario's cruise speed and yaw rate; 1 % covers the roll loop's settling left 2.5 s
    # after the turn-in (slowest pole about -3 rad/s: e^-7.5 < 0.1 %).
    v, w = fig15["turn_speed_m_s"], fig15["turn_yaw_rate_rad_s"]
    lean = -math.atan(v * w / G_M_S2)
    assert fig15["theta_star_rad"] == pytest.approx(lean, rel=1e-12)
    assert fig15["roll_steady_rad"] == pytest.approx(lean, rel=0.01)
    # The steady actuator input is zero in the turn: far below the centrifugal moment hMvw.
    assert abs(fig15["tau_steady_Nm"]) < 0.02 * H_M * M_KG * v * w


def test_zmp_section_reports_transient_peaks_and_band(page):
    fig18 = _figure(page["json"], 18)["numbers"]
    turn_in, turn_out = fig18["turn_in"], fig18["turn_out"]
    # The scenario's yaw-rate ramps run 3-4 s and 8-9 s: each peak lies inside its ramp's
    # transient window (the ramp plus the 1 s settle allowance).
    assert 3.0 <= turn_in["peak_time_s"] <= 5.0
    assert 8.0 <= turn_out["peak_time_s"] <= 10.0
    # A left turn leans the body into the turn; the turn-in and turn-out peaks are opposite.
    assert np.sign(turn_in["peak_zmp_y_m"]) == -np.sign(turn_out["peak_zmp_y_m"])
    # Band claim against the numbers stored beside it.
    steady = fig18["steady_window"]["zmp_y_max_abs_m"]
    claim = _figure(page["json"], 18)["claims"][0]
    assert claim["agree"] is (steady <= 0.01)


def test_friction_sections_show_the_simulation_parameters(page):
    for number in (12, 13):
        entry = _figure(page["json"], number)
        sim = entry["numbers"]["simulation"]
        assert sim["scenario"] == "friction"
        assert float(sim["coulomb_Nm"]) > 0
        assert f"coulomb_Nm = {sim['coulomb_Nm']}" in html.unescape(page["html"].replace("&#58;", ":"))
    assert _figure(page["json"], 12)["numbers"]["simulation"]["dither"] == "false"
    assert _figure(page["json"], 13)["numbers"]["simulation"]["dither"] == "true"


@pytest.mark.parametrize("argv", [["paper"], ["paper", "--out", "x", "--solver", "bogus"], ["paper", "--bogus"]])
def test_bad_usage_exits_2_with_one_line(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "zmp-analyze paper" in err
    assert not list(tmp_path.iterdir())
