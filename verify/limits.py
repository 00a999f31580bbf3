"""Every size the tool accepts from a user or a file, in one place.

Each limit is checked before any work starts, and the error names the option or the file
(docs/promises.md lists them).  The limits are far above what the tool's own commands need and
far below what would exhaust this machine's memory or run for days.
"""

from __future__ import annotations

MAX_HORIZON = 600.0
"""s: the longest simulated time (``--horizon``; a file's ``steps`` × ``dt``)."""

MAX_STEPS = 600_000
"""Time steps of one simulation: ``MAX_HORIZON`` at the smallest step (1 ms)."""

MAX_BUDGET = 1_000_000
"""Simulations of one falsification (``--budget``)."""

MAX_SEEDS = 10_000
"""Runs per method of ``bench falsify`` (``--seeds``, ``--mpc-seeds``)."""

MAX_DENSE = 10_000_000
"""Points of a dense reference (``--dense``, ``--mpc-dense``) and Sobol samples
(``--samples``): 80 MB per float array."""

MAX_WORKERS = 256
"""Worker processes (``--workers``, ``--processes``)."""

MAX_EVALUATIONS = 10**9
"""Box evaluations of one certification (``--max-evaluations``)."""

MAX_CERTIFICATE_BOXES = 8_000_000
"""Boxes of one certificate (an RSS certificate of the default box holds about 1.8 million).
Reading one takes about 1 GB of memory per million boxes (JSON's Python objects)."""

MAX_CERTIFICATE_BYTES = 2**30
"""A certificate file: about 66 bytes a box, so 8 million boxes fit in 1 GiB."""

MAX_SMALL_FILE_BYTES = 64 * 2**20
"""Every other file the tool reads: counterexamples, grids and boxes (TOML), saved runs,
manifests."""

MAX_JSON_DEPTH = 32
"""Nesting of arrays and objects in a JSON file the tool reads (its own files need 5)."""

MAX_TIME_LIMIT = 7 * 86_400.0
"""s: the longest search a command accepts (``--time-limit``, ``--seconds``): one week."""

MAX_REPEAT = 100
"""Timed repetitions of ``bench sweep`` (``--repeat``)."""

MAX_TIMING = 1_000_000
"""Scenarios timed one at a time by ``bench mpc`` (``--timing``)."""

MIN_WIDTH = 2.0**-30
"""The smallest box side a certification may split down to, as a share of the box's range
(``--min-width``): 30 halvings per parameter."""

MIN_DT, MAX_DT = 0.001, 0.1
"""s: the time step a run or a file may use (``--dt``; a counterexample's ``dt`` and
``1/freq``).  Contact is tested at the samples: at 0.1 s and the cases' speed bounds the
relative motion per step stays below two vehicle lengths; below 1 ms the runs get needlessly
long (and ``MAX_STEPS`` is counted at 1 ms)."""

MAX_MC_SAMPLES = 100_000_000
"""Monte Carlo samples of one ``cutin risk --monte-carlo`` estimate (about 10 s here)."""

MAX_RISK_GAP = 10_000.0
"""m: the largest |gap| and gap standard deviation ``cutin risk`` takes (10 km: a gap a
sensor could report, with room)."""

MAX_RISK_SPEED = 1_000.0
"""km/h: the largest |closing speed| and its standard deviation ``cutin risk`` takes."""

MAX_RISK_TTC = 1_000.0
"""s: the largest critical TTC ``cutin risk`` takes."""

MAX_CHECK_POINTS = 1_000
"""Random points of ``cutin sensitivity closed-loop --check`` (each costs 4 runs per parameter
and a trace; run in chunks, about 1 s per 64 points)."""

MAX_SENSITIVITY_SAMPLES = 2 ** 18
"""The largest base sample N of a global sensitivity study (``sensitivity global --samples``,
``bench sensitivity``'s samples): N·(D + 2) simulations, within ``MAX_SCENARIOS`` too."""

MAX_PARAM_FACTOR = 100.0
"""A model parameter given at the command line (``sensitivity ... --params``) is at most this
many times the larger of its default and its documented range's top."""

MAX_UNROLLED_STEPS = 4_000
"""Time steps ``sensitivity closed-loop`` unrolls into one CasADi expression (the default 36 s
horizon at 0.01 s takes about 20 s and 0.4 GB here; the graph grows with the steps)."""

MAX_HIGHD_TRACKS_BYTES = 512 * 2**20
"""A highD recording's ``NN_tracks.csv``: about 3.5 million rows at ~150 bytes a row, read into
about 0.7 GB of arrays (a real recording has up to about 1.5 million rows).  Its two meta files
are bounded by ``MAX_SMALL_FILE_BYTES``."""

MAX_HIGHD_BENCH_VEHICLES = 4_000
"""Vehicles of ``bench highd-read`` (750 frames each: 3 million rows, about 215 MB of CSV)."""

MAX_FIT_SAMPLES = 1_000_000
"""Monte Carlo scenarios per model of ``highd fit`` (``--samples``): about 100 s per
rule-based model here (10,000 take 1 s)."""

MAX_FIT_MPC_SAMPLES = 1_000
"""Scenarios of the MPC in ``highd fit`` (``--mpc-samples``): about 0.7 s each here, 12
minutes."""

MAX_EVENTS_BYTES = 512 * 2**20
"""A cut-in events file (``highd extract --out``, Parquet): about 300 kB an event with its
neighbours' tracks at 25 Hz, so some 1,700 events of full tracks (compressed, more)."""

MAX_EVENTS = 100_000
"""Events of one events file (the whole highD dataset holds a few thousand cut-ins)."""

MAX_EVENT_VEHICLES = 256
"""Tracks of one event (the follower, the cut-in and the others around them)."""

MAX_EVENT_SAMPLES = 20_000_000
"""Track samples of one events file, all events and tracks together: five float64 columns,
800 MB once read."""

MAX_TRACK_LENGTH = 30.0
"""m, a recorded vehicle's length in an events file (highD's longest trucks are some 25 m;
longer is a corrupt or tampered file)."""

MAX_TRACK_WIDTH = 5.0
"""m, a recorded vehicle's width in an events file (road vehicles are at most 2.6 m wide)."""

MAX_TRACK_DISTANCE = 5_000.0
"""m, the largest |s| and |d| of an events file's track sample (a window of 15 s at 250 km/h
spans about 1 km; highD's stretch is 420 m long)."""

MAX_TRACK_TIME = 60.0
"""s, the largest |t| of an events file's track sample (the extraction stores 3 s before the
reference instant to 12 s after it, ``cases.recorded_cut_in``'s closed-form events 20 s
after it)."""

MAX_TRACK_LATERAL_SPEED = 10.0
"""m/s, the largest |vd| of an events file's track sample (a lane change peaks at about
2.5 m/s)."""

MAX_PREDICTOR_BYTES = 64 * 2**20
"""A predictor model file (``predictor train --out``): 15 LightGBM text models of 200 trees of
15 leaves take about 5 MB."""

MAX_PREDICTOR_SAMPLES = 5_000_000
"""Samples one ``predictor train`` or ``evaluate`` takes (about 1 GB of features and targets;
a 15-minute highD recording gives about 100,000)."""

MAX_HIGHD_MINUTES = 30.0
"""min of one generated highD recording (``highd generate --minutes``): at the densest traffic
about 3 million rows, within ``MAX_HIGHD_TRACKS_BYTES``; highD's last about 17."""

MAX_HIGHD_RECORDINGS = 99
"""Recordings of one ``highd generate`` (``--recordings``; highD names them with two
digits)."""

MAX_HIGHD_FLOW = 3_600.0
"""vehicles/h per lane of generated background traffic (``highd generate --flow``): one a
second, above what the car-following law lets through."""

MAX_HIGHD_CUT_INS = 500
"""Planted cut-ins of one generated recording (``highd generate --cut-ins``)."""

MAX_HIGHD_NOISE = 10.0
"""The largest standard deviation of ``highd generate --noise`` (m, m/s, m/s²)."""
