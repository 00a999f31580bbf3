"""The distribution of recorded cut-ins (verify/highd/fit.py and its two methods) and the crash
probabilities under it (verify/highd/crash_rate.py, ``cutin highd fit``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest, norm, spearmanr

from cases import InputError
from cases.recorded import RecordedEvent, RecordedTrack
from verify.cli import main
from verify.highd.crash_rate import clopper_pearson, crash_estimates, estimate
from verify.highd.events import write_events
from verify.highd.fit import MIN_ACCEPTANCE, MIN_EVENTS, PARAMETERS, fit, in_box

BOX = {"v_ego": (0.0, 250.0), "v_cut": (0.0, 250.0), "dx0": (0.0, 300.0), "v_lat": (0.0, 3.0)}

MEAN = np.array([110.0, 95.0, 25.0, 0.8])
SD = np.array([15.0, 15.0, 10.0, 0.3])
CORR = np.array([[1.0, 0.8, 0.2, -0.1],
                 [0.8, 1.0, 0.3, -0.1],
                 [0.2, 0.3, 1.0, 0.3],
                 [-0.1, -0.1, 0.3, 1.0]])
"""A known Gaussian copula, roughly the shape of motorway cut-ins."""

TRUTH_BOX = {"v_ego": (70.0, 150.0), "v_cut": (60.0, 130.0), "dx0": (2.0, 80.0),
             "v_lat": (0.2, 1.6)}
"""The box the known distribution is truncated to (the fit is truncated to it too)."""


def known(n: int, seed: int, lognormal_gap: bool = False) -> np.ndarray:
    """n points of the known distribution truncated to ``TRUTH_BOX`` (by rejection): a
    correlated Gaussian, or, with ``lognormal_gap``, the same Gaussian copula with a lognormal
    dx0 (median 25 m): a skewed marginal, as real gaps are."""
    rng = np.random.default_rng(seed)
    out = np.empty((0, 4))
    while out.shape[0] < n:
        z = rng.multivariate_normal(np.zeros(4), CORR, 4 * n)
        x = MEAN + SD * z
        if lognormal_gap:
            x[:, 2] = 25.0 * np.exp(0.6 * z[:, 2])
        out = np.concatenate([out, x[in_box(x, TRUTH_BOX)]])
    return out[:n]


def columns(x: np.ndarray) -> dict[str, np.ndarray]:
    return dict(zip(PARAMETERS, x.T))


def recovery(method: str, lognormal_gap: bool, n: int = 3_000, seed: int = 1
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(largest quantile error / SD per parameter, largest rank-correlation error, the KS
    statistic per parameter) of 20,000 draws of a fit to n points of the known law, against
    20,000 fresh points of the law (docs/highd-fit.md's table)."""
    from scipy.stats import ks_2samp

    truth = known(20_000, 1000 + seed, lognormal_gap)
    fitted = fit(columns(known(n, seed, lognormal_gap)), TRUTH_BOX, method, seed=3)
    s = fitted.sample(20_000, seed=4)
    sample = np.stack([s[p] for p in PARAMETERS], axis=1)
    q = (0.05, 0.25, 0.5, 0.75, 0.95)
    err = np.abs(np.quantile(sample, q, axis=0) - np.quantile(truth, q, axis=0)).max(axis=0)
    scale = truth.std(axis=0)
    rho_err = np.abs(spearmanr(sample).statistic - spearmanr(truth).statistic).max()
    ks = np.array([ks_2samp(sample[:, j], truth[:, j]).statistic for j in range(4)])
    return err / scale, np.asarray(rho_err), ks


@pytest.mark.parametrize("lognormal_gap", [False, True], ids=["gaussian", "lognormal-gap"])
def test_copula_recovers_a_known_truncated_law(lognormal_gap: bool) -> None:
    """Quantiles (5 to 95%) of every marginal within 0.12 SD, rank correlations within 0.08,
    and every marginal's KS statistic against the law below 0.035: some 3 standard errors of
    each at 3,000 events (a 5% quantile's is 0.04 SD, a rank correlation's 0.02, and the KS
    statistic's noise level 0.87/sqrt(3,000) = 0.016; over 8 sets of 3,000 the largest were
    0.092, 0.061 and 0.025)."""
    quantile_err, rho_err, ks = recovery("copula", lognormal_gap)
    assert np.all(quantile_err < 0.12), quantile_err
    assert rho_err < 0.08
    assert np.all(ks < 0.035), ks


def test_kde_smooths_a_skewed_marginal_more_than_the_copula() -> None:
    """The reason the copula is the default: a 4-D kernel's Gaussian blur widens a skewed
    marginal (here the lognormal gap); the KDE still recovers the rank correlations."""
    q_kde, rho_kde, ks_kde = recovery("kde", True)
    q_cop, _, ks_cop = recovery("copula", True)
    assert rho_kde < 0.08
    assert ks_kde[2] > 1.5 * ks_cop[2] and q_kde[2] > q_cop[2]


def test_truncation_keeps_the_box_and_measures_its_mass() -> None:
    """Every sample in the box; the acceptance rate is the fit's mass in the box, here the
    known law's (dx0 > 25 m holds about half of it); the same seed gives the same samples."""
    data = known(3_000, 1)
    half = dict(TRUTH_BOX, dx0=(25.0, 80.0))
    fitted = fit(columns(data), half, "copula", seed=5)
    assert abs(fitted.acceptance - np.mean(data[:, 2] >= 25.0)) < 0.03
    assert fitted.events == 3_000 and fitted.events_in_box == int(np.sum(data[:, 2] >= 25.0))
    a, b, c = fitted.sample(5_000, 7), fitted.sample(5_000, 7), fitted.sample(5_000, 8)
    x = np.stack([a[p] for p in PARAMETERS], axis=1)
    assert x.shape == (5_000, 4) and in_box(x, half).all()
    assert all(np.array_equal(a[p], b[p]) for p in PARAMETERS)
    assert not np.array_equal(a["dx0"], c["dx0"])


def test_a_box_that_holds_almost_none_of_the_fit_is_refused() -> None:
    far = dict(BOX, dx0=(200.0, 300.0))
    with pytest.raises(InputError, match=f"at least {100 * MIN_ACCEPTANCE:g}% is needed"):
        fit(columns(known(500, 1)), far, "copula")


@pytest.mark.parametrize("method", ["copula", "kde"])
def test_too_few_events_and_degenerate_data_are_refused(method: str) -> None:
    data = known(MIN_EVENTS, 1)
    fit(columns(data), BOX, method)  # the minimum is enough
    with pytest.raises(InputError, match=f"at least {MIN_EVENTS} are needed"):
        fit(columns(data[:-1]), BOX, method)
    flat = data.copy()
    flat[:, 3] = 1.0
    with pytest.raises(InputError, match="v_lat is the same in every event"):
        fit(columns(flat), BOX, method)
    dependent = data.copy()
    dependent[:, 1] = dependent[:, 0] - 10.0  # v_cut a function of v_ego
    with pytest.raises(InputError, match="linear function of the others"):
        fit(columns(dependent), BOX, method)
    bad = data.copy()
    bad[3, 2] = np.nan
    with pytest.raises(InputError, match="dx0 holds a value that is not a finite number"):
        fit(columns(bad), BOX, method)


def test_clopper_pearson_is_the_exact_binomial_interval() -> None:
    """Against scipy's own exact interval, and its closed form at 0 and n crashes."""
    for k, n in ((0, 10), (1, 10), (7, 50), (50, 50), (3, 10_000)):
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
        assert clopper_pearson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)
    assert clopper_pearson(0, 10)[1] == pytest.approx(1 - 0.025 ** (1 / 10))
    r = estimate(np.array([True, False, False, True]))
    assert (r["crashes"], r["samples"], r["probability"]) == (2, 4, 0.5)
    assert r["ci95"][0] < 0.5 < r["ci95"][1]


def test_the_normal_scores_keep_a_known_copula_correlation() -> None:
    """The copula's correlation matrix from 3,000 points of a Gaussian copula with uniform
    marginals (x = Φ(z)): the generating matrix, within sampling error."""
    from verify.highd.fit_copula import fit_copula

    z = np.random.default_rng(9).multivariate_normal(np.zeros(4), CORR, 3_000)
    copula = fit_copula(norm.cdf(z))
    assert np.abs(copula.correlation - CORR).max() < 0.05


def test_the_crash_probability_under_a_good_fit_matches_the_events_own_rate() -> None:
    """3,000 events of the known law: the Monte Carlo estimate under their fit and the
    empirical rate at the events themselves estimate the same probability, so their 95%
    intervals overlap; the MPC runs on the first ``mpc_samples`` only."""
    data = columns(known(3_000, 1))
    fitted = fit(data, TRUTH_BOX, "copula", seed=1)
    mc, own, flags = crash_estimates(fitted, data, ["Reg157"], 3_000, 1, seed=2)
    m, e = mc["Reg157"], own["Reg157"]
    assert m["samples"] == e["samples"] == flags["Reg157"].size == 3_000
    assert 30 < e["crashes"] < 2_970  # (a rate away from 0 and 1, so the check has teeth)
    assert m["ci95"][0] <= e["ci95"][1] and e["ci95"][0] <= m["ci95"][1]


def _event(i: int, v_ego: float, v_cut: float, dx0: float, v_lat: float) -> RecordedEvent:
    """An event with the given parameters and one-sample tracks (the fit reads only the
    parameters; the tracks agree with them, as the events file's reader checks: the cut-in
    from the left, d > 0, moving right at v_lat)."""
    def track(vid: int, s: float, d: float, v: float, vd: float = 0.0) -> RecordedTrack:
        return RecordedTrack(vid, 4.5, 1.8, np.zeros(1), np.array([s]), np.array([d]),
                             np.array([v]), np.array([vd]))

    return RecordedEvent(recording=1, cut_in_id=2 * i + 2, follower_id=2 * i + 1, frame=i,
                         frame_rate=25.0, direction=2, lane_from=7, lane_to=8, v_ego=v_ego,
                         v_cut=v_cut, dx0=dx0, v_lat=v_lat,
                         follower=track(2 * i + 1, 0.0, 0.0, v_ego / 3.6),
                         cut_in=track(2 * i + 2, dx0 + 4.5, 2.0, v_cut / 3.6, -v_lat))


def events_file(path: Path, x: np.ndarray) -> str:
    write_events(path, [_event(i, *map(float, row)) for i, row in enumerate(x)])
    return str(path)


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_highd_fit_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Per model crashes, samples, probability and its interval; the events' own rate at the
    events in the box; the same seed gives the same figures; the MPC on --mpc-samples."""
    path = events_file(tmp_path / "events.parquet", known(200, 1))
    argv = ["highd", "fit", path, "--model", "RSS,MPC", "--samples", "300", "--mpc-samples",
            "1", "--box", "dx0=5:80", "--seed", "3", "--json"]
    code, out, err = _run(argv, capsys)
    assert code == 0 and "RSS (fit)" in err
    doc = json.loads(out)
    rss, mpc = doc["models"]["RSS"], doc["models"]["MPC"]
    assert (rss["samples"], mpc["samples"]) == (300, 1)
    assert rss["probability"] == rss["crashes"] / 300
    assert rss["ci95"][0] <= rss["probability"] <= rss["ci95"][1]
    inside = int(np.sum(known(200, 1)[:, 2] >= 5.0))
    assert doc["fit"]["events"] == 200 and doc["fit"]["events_in_box"] == inside
    assert doc["at_events"]["RSS"]["samples"] == inside and doc["at_events"]["MPC"]["samples"] == 1
    assert set(doc["fit"]["ks"]) == set(PARAMETERS) and doc["fit"]["box"]["dx0"] == [5.0, 80.0]
    argv[argv.index("RSS,MPC")] = "RSS"
    again = json.loads(_run(argv, capsys)[1])
    assert again["models"]["RSS"] == rss and again["fit"]["ks"] == doc["fit"]["ks"]


@pytest.mark.parametrize("change, words", [
    ("few", f"at least {MIN_EVENTS} are needed"),
    ("constant", "v_cut is the same in every event"),
    ("samples", "--samples: 1,000,001 is not from 1 to 1,000,000"),
    ("plot-mpc", "--plot-model MPC"),
    ("twice", "--model 'IDM,IDM': IDM is in the list twice"),
])
def test_highd_fit_refuses_in_one_line(change: str, words: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    x = known(MIN_EVENTS - 1 if change == "few" else 40, 1)
    if change == "constant":
        x[:, 1] = 80.0
    argv = ["highd", "fit", events_file(tmp_path / "e.parquet", x), "--samples", "10"]
    if change == "samples":
        argv[-1] = "1000001"
    if change == "plot-mpc":
        argv += ["--model", "MPC", "--plot", str(tmp_path / "p.png")]
    if change == "twice":
        argv += ["--model", "IDM,IDM"]
    code, _, err = _run(argv, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], err


def test_highd_fit_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                        monkeypatch: pytest.MonkeyPatch) -> None:
    """--plot writes the figure and names it (the JRC grids cut to their panel v_ego = 130,
    v_cut = 100 km/h here, to keep the test short)."""
    from verify.cli import highd_fit

    def one_panel(case: object) -> dict[str, np.ndarray]:
        g = full(case)
        keep = (g["v_ego"] == 130.0) & (g["v_cut"] == 100.0)
        return {p: v[keep] for p, v in g.items()}

    full = highd_fit.map_grid
    monkeypatch.setattr(highd_fit, "map_grid", one_panel)
    target = tmp_path / "events.svg"
    code, out, _ = _run(["highd", "fit", events_file(tmp_path / "e.parquet", known(40, 1)),
                         "--model", "IDM", "--samples", "50", "--plot", str(target), "--json"],
                        capsys)
    assert code == 0 and json.loads(out)["files"] == {"plot": str(target)}
    assert b"<svg" in target.read_bytes()[:400]


def test_events_over_crash_maps(tmp_path: Path) -> None:
    """Each event in the panel of its nearest grid pair; the figure is written."""
    from cases import CASES
    from verify.report.plots.highd_fit import nearest_panel, plot_events_on_crash_maps

    pairs = np.array([[70.0, 10.0], [70.0, 40.0], [130.0, 100.0]])
    where = nearest_panel(pairs, np.array([72.0, 75.0, 120.0, 60.0]),
                          np.array([20.0, 30.0, 140.0, 90.0]))
    assert list(where) == [0, 1, 2, 1]
    g = np.meshgrid([70.0, 130.0], [10.0, 100.0], [1.0, 3.0, 5.0], [0.5, 1.0], indexing="ij")
    grid = dict(zip(PARAMETERS, (a.ravel() for a in g)))
    contact = grid["dx0"] < 2
    ev = columns(known(30, 1))
    target = tmp_path / "map.png"
    plot_events_on_crash_maps(CASES["cut_in"], grid, contact, np.full(contact.size, 3.0), ev,
                              ev["dx0"] < 10, "t", target)
    assert target.stat().st_size > 10_000
