"""The design of the paper's experiments: which runs, which horizons, and the chosen criteria.

Constants only (no computation, no imports from the rest of ``experiments``; nothing heavy, so the
CLI's ``--help`` can read them), so every
experiment module, the report and the benchmark read the same numbers from one place.
"""

from __future__ import annotations

from ..analysis.labels import PLANNER_NAMES, planner_display_name  # noqa: F401  (re-exported)

#: The runs of experiments 2 and 3: (label, planner model, CG-height factor).
PLANNER_RUNS = (
    ("particle", "particle", 1.0),
    ("kinematic", "kinematic", 1.0),
    ("new 0.95 h_cg", "double_track", 0.95),
    ("new 1.05 h_cg", "double_track", 1.05),
)

#: The two horizons: (experiment, N, |a_y| limit [g] or None). Experiment 2 is the linear
#: region (with the 0.3 g limit), experiment 3 the nonlinear one.
EXPERIMENTS = (
    ("exp2", 25, 0.3),
    ("exp3", 13, None),
)

#: The paper's Table 1 [s]: (planner, N) -> average computation time (i7-6700, MATLAB, no codegen).
PAPER_TABLE1 = {("particle", 13): 0.092, ("kinematic", 13): 0.11, ("double_track", 13): 0.11,
                ("particle", 25): 0.11, ("kinematic", 25): 0.13, ("double_track", 25): 0.16}

#: Thresholds used to judge the findings (chosen; stated in the report).
CRITERIA = {
    "linear_alpha_ratio": 0.85,      # finding 1: max |alpha|/alpha0 stays in eq. 7's linear branch
    "small_ltr": 0.35,               # finding 1: max lateral load-transfer ratio of an axle
    "coincide_y_m": 0.10,            # finding 1: max |y_e(0.95) - y_e(1.05)| over s [m]
    "coincide_yaw": 0.10,            # finding 1: max |r(0.95) - r(1.05)| / max |r|
    "strong_difference": 0.25,       # finding 2: max |r_new - r_ref| / max |r_new| in the manoeuvre
    "large_ltr": 0.5,                # finding 3: max lateral load-transfer ratio
    "saturation_ratio": 1.75,        # finding 3: inside tyre reaches |alpha| >= 1.75 alpha0
    "little_more_compute": 2.0,      # finding 5: mean solve time new / slowest reference at N = 13
}

#: Finding 1: the lateral-acceleration limit of experiment 2 [g] and the smallest collision-
#: ellipse value that counts as outside the ellipse (eq. 10: 1 on its boundary) [-].
LATERAL_LIMIT_G = 0.3
ELLIPSE_MIN = 0.999

#: Finding 5: repeated timing measurements of the N = 13 planners, interleaved (one pass of
#: every planner per repeat, the order rotated from repeat to repeat).
TIMING_REPEATS = 5

#: Experiment 5: planners (label, model) and SUV variants (CG-height factors) in closed loop.
CLOSED_LOOP_PLANNERS = (("particle", "particle"), ("kinematic", "kinematic"), ("new", "double_track"))
CG_FACTORS = (0.95, 1.05)

#: Experiment 5: the vehicle did not follow a plan if (chosen criteria, stated in the report) the
#: tracking controller was at a limit for this long or longer [s], or the yaw rate missed the
#: reference by this much [rad/s].
FOLLOW_CRITERIA = {
    "saturation_time_s": 0.2,
    "yaw_rate_error_max_radps": 0.1,
}

# -- experiment 1 (sine steer, Fig. 4) -----------------------------------------------------------

#: Goals on the yaw-rate NRMSE [-]: linear-range amplitude and near-limit amplitude.
GOAL_LINEAR = 0.05
GOAL_LIMIT = 0.10
#: The default runs: (label, planner-model peak lateral acceleration target [g]).
DEFAULT_TARGETS = (("small", 0.25), ("large", 0.70))
#: A given amplitude whose 8-DOF peak |a_y| is below this [g] counts as linear range.
LINEAR_RANGE_MAX_G = 0.45
#: A g target counts as reached if the planner model's peak is within this fraction of it.
TARGET_TOLERANCE = 0.05
#: Upper bound of a g target [g].
MAX_TARGET_G = 1.2
#: The manoeuvre: initial and held speed [m/s], sine frequency [Hz], whole periods,
#: straight-ahead settle [s] and sample/hold interval [s].
SPEED_MPS = 20.0
FREQUENCY_HZ = 0.5
PERIODS = 1
SETTLE_S = 2.0
DT_S = 0.005
