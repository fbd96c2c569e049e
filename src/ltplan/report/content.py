"""The report's content: the blocks of every section, from the results, findings and timing.

Numbers are rounded where they are written; every finding is given as sentences (claim, verdict,
reason, method) and a table of its checks, each in the check's own rounding.
"""

from __future__ import annotations

import datetime as _dt
import math

import numpy as np

from .. import __version__
from ..experiments.design import CRITERIA, EXPERIMENTS, planner_display_name
from ..experiments.results import PaperResults
from ..models.double_track import planner_tyre
from ..config import Weights
from ..vehicle import load_vehicle
from .render import Block


def _fmt(x, digits: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, float):
        if not math.isfinite(x):
            return "-"
        return f"{x:.{digits}g}" if abs(x) < 1e4 else f"{x:.0f}"
    return str(x)


def parameter_rows(res: PaperResults) -> list[list[str]]:
    """Every parameter value used, with its unit and where it comes from."""
    suv = load_vehicle("suv")
    st = planner_tyre(suv)
    sc = res.scenario
    w = Weights()
    rows = [
        ["vehicle", "SUV preset (E-class SUV)", "", "CarSim 2019/2020 E-Class SUV (docs/model.md)"],
        ["total / sprung mass", f"{suv.mass_kg:g} / {suv.sprung_mass_kg:g}", "kg", "CarSim"],
        ["yaw inertia; sprung roll inertia", f"{suv.yaw_inertia_kgm2:g}; {suv.roll_inertia_sprung_kgm2:g}", "kg m^2", "CarSim"],
        ["l_f; l_r", f"{suv.l_f_m:g}; {suv.l_r_m:g}", "m", "CarSim"],
        ["CG height h_cg (variants 0.95 / 1.05 h_cg)",
         f"{suv.h_cg_m:g} ({0.95 * suv.h_cg_m:.4g} / {1.05 * suv.h_cg_m:.4g})", "m", "CarSim; variants: paper"],
        ["roll-centre heights front / rear", f"{suv.h_rc_front_m:g} / {suv.h_rc_rear_m:g}", "m", "assumed (docs/model.md)"],
        ["track front / rear", f"{suv.track_front_m:g} / {suv.track_rear_m:g}", "m", "assumed (docs/model.md)"],
        ["roll stiffness front / rear", f"{suv.roll_stiffness_front_Nm_per_rad:g} / {suv.roll_stiffness_rear_Nm_per_rad:g}",
         "N m/rad", "assumed (docs/model.md)"],
        ["roll damping front / rear", f"{suv.roll_damping_front_Nms_per_rad:g} / {suv.roll_damping_rear_Nms_per_rad:g}",
         "N m s/rad", "assumed (docs/model.md)"],
        ["wheel radius; spin inertia", f"{suv.wheel_radius_m:g}; {suv.wheel_inertia_kgm2:g}", "m; kg m^2", "assumed"],
        ["max power P_max", f"{suv.max_power_W / 1e3:g}", "kW", "chosen (docs/model.md)"],
        ["max road-wheel angle; rate", f"{suv.max_steer_rad:g}; {suv.max_steer_rate_radps:g}", "rad; rad/s",
         "chosen (docs/model.md)"],
        ["road friction mu", f"{suv.mu:g}", "-", "chosen (dry road)"],
        ["tyre", "Magic Formula 5.2, passenger_car.tir", "", "lateral: chosen (paper's peak law); long./combined: ADAMS sample"],
        ["p_Cy1, p_Dy1, p_Dy2, p_Ey1, p_Ky1, p_Ky2",
         f"{suv.tyre.pcy1:g}, {suv.tyre.pdy1:g}, {suv.tyre.pdy2:g}, {suv.tyre.pey1:g}, {suv.tyre.pky1:g}, {suv.tyre.pky2:g}",
         "-", "chosen (docs/model.md)"],
        ["eq. 7 c1, c2 (fit of K_y over Fz in "
         f"[{st.fit_range_N[0]:.0f}, {st.fit_range_N[1]:.0f}] N)", f"{st.c1:.5g}, {st.c2:.3e}", "1/rad, 1/(N rad)",
         f"least squares (max error {100 * st.fit_max_rel_error:.1f} %)"],
        ["sample time T_s", f"{sc.planner.ts_s:g}", "s", "paper"],
        ["horizons N", "25 (exp. 2), 13 (exp. 3)", "-", "paper"],
        ["lateral limit (exp. 2)", "0.3", "g", "paper"],
        ["Q (y_e, v, v - zeta)", ", ".join(f"{x:g}" for x in w.q), "-", "chosen (docs/model.md)"],
        ["R (delta, F_X, u_CA)", ", ".join(f"{x:g}" for x in w.r), "-", "chosen (docs/model.md)"],
        ["S (delta, F_X, u_CA)", ", ".join(f"{x:g}" for x in w.s), "-", "chosen (docs/model.md)"],
        ["T (J_alpha)", f"{w.t:g}", "1/rad^2", "chosen (docs/model.md)"],
        ["reference planners' weights", "R, S converted by psidot = v_ref delta / L, a = F_X / m", "", "chosen"],
        ["lateral buffer y_buffer", f"{sc.planner.y_buffer_m:g}", "m", "paper"],
        ["road", f"straight, edges {sc.y_right_edge_m:g} / {sc.y_left_edge_m:g}, lane centre {sc.y_ref_m:g}", "m",
         "chosen (two 3.5 m lanes)"],
        ["ego start; reference speed", f"s = {sc.ego_s0_m:g} m, v = {sc.ego_speed_mps:g}; {sc.v_ref_mps:g}", "m/s", "paper"],
        ["ego size", f"{suv.length_m:g} x {suv.width_m:g}", "m", "chosen"],
    ]
    for o in sc.obstacles:
        rows.append([f"obstacle '{o.name}'", f"s0 = {o.s0_m:g}, y = {o.y0_m:g}, v_t = {o.v_t_mps:g} m/s, "
                     f"{o.length_m:g} x {o.width_m:g} m", "m", "chosen (docs/model.md)"])
    rows.append(["simulated time", f"{sc.duration_s:g}", "s", "chosen"])
    return rows


def build_blocks(res: PaperResults, findings: list[dict], timing: list[dict], figures: dict[str, str],
                 machine: dict, command: str, closed: dict | None = None) -> list[Block]:
    b: list[Block] = []
    b.append(Block("h1", "ltplan: reproduction of Ahmed & Shim, 'Consideration of Vehicle Characteristics on the "
                         "Motion Planner Algorithm'"))
    b.append(Block("p", f"Generated {_dt.datetime.now().isoformat(timespec='seconds')} by ltplan {__version__} "
                        f"(`{command}`), in {res.wall_time_s:.0f} s on {machine['cpu']} ({machine['cores']} cores)"
                        + (f", of which {res.compile_time_s:.0f} s compiling planner NLPs to C (cached for later runs)"
                           if res.compile_time_s else "") + "."
                        + (" QUICK MODE: shortened runs; not the full reproduction." if res.quick else "")
                        + (" INTERRUPTED: only the runs finished before Ctrl-C are reported." if res.interrupted else "")))
    b.append(Block("h2", "What was run"))
    b.append(Block("p", "Experiment 1: 0.5 Hz sine steer at 20 m/s, planner model (6) against the 8-DOF model with "
                        "Magic Formula tyres (Fig. 4). Experiments 2 and 3: the paper scenario (static car in the ego "
                        "lane, oncoming car), particle, kinematic and the new planner with the SUV at 0.95 and 1.05 "
                        "h_cg, at N = 25 with |a_y| <= 0.3 g (Figs. 7, 8) and at N = 13 without it (Figs. 9, 10); "
                        "each planner propagates its own model (no tracking controller, as in the paper). "
                        "Experiment 4: solve times of experiments 2 and 3 (Table 1), and repeated, interleaved "
                        "timing passes of the N = 13 planners for finding 5."
                        + (" Planner NLPs compiled to C (generated by CasADi, gcc -O1)." if res.codegen else
                           " Planner NLPs evaluated by CasADi's virtual machine (no code generation).")
                        + " Equations, the fixes to the paper and the data sources: docs/model.md."))
    b.extend(_findings_blocks(findings))
    b.extend(_experiment1_blocks(res, figures))
    for exp, horizon, ay in EXPERIMENTS:
        b.extend(_planner_run_blocks(res, exp, horizon, ay, figures))
    b.extend(_timing_blocks(timing, machine))
    if closed is not None:
        b.extend(_closed_loop_blocks(res, closed, figures))
    b.append(Block("h2", "Parameters used"))
    b.append(Block("table", headers=["parameter", "value", "unit", "source"], rows=parameter_rows(res)))
    b.append(Block("p", "Finding criteria (chosen before the runs): "
                        + "; ".join(f"{k} = {v:g}" for k, v in CRITERIA.items()) + "."))
    return b


#: How each finding is measured (the report's explanation beside the verdict).
FINDING_METHODS = {
    1: "Measured on the four N = 25 runs: collision and the smallest value of each obstacle's collision ellipse "
       "(eq. 10; 1 on its boundary), the peak |a_y| (sum of the lateral tyre forces / m), and for the new planner "
       "the peak |alpha|/alpha0 over the four tyres (eq. 7 is linear up to 0.85) and the peak axle load-transfer "
       "ratio |Fz_r - Fz_l| / (Fz_r + Fz_l). The two SUV variants' paths and yaw rates are compared on a common "
       "grid of s.",
    2: "Measured over the evasive manoeuvre (50 m before the static car to 30 m after it) on a common grid of "
       "s: the largest difference between the new planner's yaw rate (SUV at 0.95 h_cg) and each reference "
       "planner's, divided by the new planner's peak yaw rate. The N = 13 lateral-acceleration figure shows the "
       "contrast.",
    3: "Measured on both N = 13 new-planner runs: the peak axle load-transfer ratio, and the peak |alpha|/alpha0 "
       "of the tyres on the inside of the turn (eq. 7 saturates at 1.75 alpha0). Figure 10 shows |alpha|/alpha0 "
       "of every tyre against both corners.",
    4: "Measured over the evasive manoeuvre: the peak load-transfer ratio, the peak steering angle and the peak "
       "yaw rate of the 1.05 h_cg SUV minus those of the 0.95 h_cg SUV; each must be positive at the stated "
       "rounding.",
    5: "Measured in repeated, interleaved timing passes of the N = 13 planners (each pass replays every solve "
       "of a planner's experiment-3 run, started cold: the same problems and warm starts, without the "
       "simulation around them; the order rotates between passes): per pass, the mean solve time of the new "
       "planner (mean of both SUV variants) over that of the slower reference planner. The verdict uses the "
       "middle half of the passes: undecided if it straddles the criterion.",
}


def _findings_blocks(findings: list[dict]) -> list[Block]:
    b = [Block("h2", "Findings"),
         Block("table", headers=["#", "paper's finding", "verdict", "reason"],
               rows=[[f["id"], f["claim"], f["verdict"].upper(), f["reason"]] for f in findings])]
    notes = {n_id: text for n_id, text in _finding_notes(findings)}
    for f in findings:
        b.append(Block("h3", f"Finding {f['id']}: {f['verdict'].upper()}"))
        b.append(Block("p", f"Claim: {f['claim']} Verdict: {f['verdict']}. {f['reason']}"))
        b.append(Block("p", FINDING_METHODS[f["id"]]))
        if f["checks"]:
            b.append(Block("table", headers=["check", "measured", "criterion", "margin", "met"],
                           rows=[_check_row(c) for c in f["checks"]]))
        if f["id"] == 5 and f["numbers"]:
            n = f["numbers"]
            b.append(Block("table", headers=["pass", "new planner, mean [ms]", "slower reference, mean [ms]", "ratio"],
                           rows=[[k + 1, f"{a:.2f}", f"{r:.2f}", f"{q:.2f}x"] for k, (a, r, q) in
                                 enumerate(zip(n["mean_solve_ms_new"], n["mean_solve_ms_slowest_reference"],
                                               n["ratios"]))]))
        if f["id"] in notes:
            b.append(Block("p", notes[f["id"]]))
    return b


def _check_row(c: dict) -> list[str]:
    """One check of ``summary.json`` as a table row, in the check's own rounding."""
    met = {True: "yes", False: "NO", None: "undecided"}[c["passed"]]
    return [c["what"], c["measured_text"], c["criterion_text"], c["margin_text"], met]


def _experiment1_blocks(res: PaperResults, figures: dict[str, str]) -> list[Block]:
    b = [Block("h2", "Experiment 1: planner model vs 8-DOF model (Fig. 4)"),
         Block("table", headers=["amplitude", "A [deg]", "peak |a_y| 8-DOF [g]", "peak |a_y| planner [g]",
                                 "NRMSE yaw rate", "NRMSE a_y", "NRMSE v_y", "goal (yaw rate)", "met"],
               rows=[[r["label"], f"{math.degrees(r['amplitude_rad']):.2f}", f"{r['peak_lat_acc_g_8dof']:.3f}",
                      f"{r['peak_lat_acc_g_planner']:.3f}", f"{100 * r['nrmse_yaw_rate']:.1f} %",
                      f"{100 * r['nrmse_lat_acc']:.1f} %", f"{100 * r['nrmse_v_y']:.1f} %",
                      f"<= {100 * r['goal_nrmse_yaw_rate']:g} %", _fmt(bool(r["goal_met"]))]
                     for r in res.sine_steer]),
         Block("p", "NRMSE = RMS(planner - 8-DOF) / RMS(8-DOF) over the run (1 period + 2 s settle). Near the "
                    "limit the planner model is stiffer than the 8-DOF model: the Magic Formula curve of this tyre "
                    "(p_Cy1 = 1.3, p_Ey1 = -1) rounds off well before eq. 7's 0.85 alpha0 corner (0.73 F_peak "
                    "at 0.85 alpha0 against eq. 7's 0.85 F_peak) and peaks at about 2.4 alpha0, and the planner's "
                    "steady-state load transfer leads the 8-DOF model's dynamic roll.")]
    if "fig4" in figures:
        b.append(Block("figure", "Fig. 4: 8-DOF vs planner model, sine steer", path=figures["fig4"]))
    return b


def _planner_run_blocks(res: PaperResults, exp: str, horizon: int, ay: float | None,
                        figures: dict[str, str]) -> list[Block]:
    runs = [r for r in res.runs if r.experiment == exp]
    if not runs:
        return []
    name = "Experiment 2: linear region" if exp == "exp2" else "Experiment 3: nonlinear region"
    b = [Block("h2", f"{name} (N = {horizon}" + (f", |a_y| <= {ay:g} g)" if ay else ")")),
         Block("table", headers=["run", "collision", "min ellipse", "min clearance [m]", "peak |a_y| [g]",
                                 "peak |r| [deg/s]", "peak |delta| [deg]", "non-converged", "median solve [ms]", "CSV"],
               rows=[[r.label, _fmt(r.summary["collision"]), f"{min(r.summary['min_ellipse_value']):.3f}",
                      ", ".join(f"{c:.2f}" for c in r.summary["min_clearance_m"]),
                      f"{r.summary['max_abs_lat_acc_g']:.3f}", f"{math.degrees(r.summary['max_abs_yaw_rate_radps']):.1f}",
                      "-" if r.summary.get("max_abs_steer_rad") is None
                      else f"{math.degrees(r.summary['max_abs_steer_rad']):.2f}",
                      _fmt(r.summary["non_converged_steps"]), f"{r.summary['solve_time_ms']['median']:.1f}", r.csv]
                     for r in runs])]
    states, loads = ("fig7", "fig8") if exp == "exp2" else ("fig9", "fig10")
    if states in figures:
        b.append(Block("figure", f"Fig. {states[3:]}: planner states against s", path=figures[states]))
    if exp == "exp3" and "fig_lat_acc_N13" in figures:
        b.append(Block("figure", "Lateral acceleration at N = 13 in the evasive manoeuvre (finding 2)",
                       path=figures["fig_lat_acc_N13"]))
    if loads in figures:
        b.append(Block("figure", f"Fig. {loads[3:]}: new planner load transfer, tyre forces and |alpha|/alpha0 "
                                 "against eq. 7's corners", path=figures[loads]))
    return b


def _timing_blocks(timing: list[dict], machine: dict) -> list[Block]:
    b = [Block("h2", "Experiment 4: computation time (Table 1)"),
         Block("p", f"This machine: {machine['cpu']}, {machine['cores']} cores, {machine['platform']}, Python "
                    f"{machine['python']}, CasADi {machine['casadi']}. Paper: Intel i7-6700 3.4 GHz, CasADi 3.6.5 "
                    "from MATLAB, IPOPT, no code generation. Solve time = wall time of one IPOPT solve per "
                    "planner step (warm-started).")]
    headers = ["planner", "N", "mean [ms]", "median [ms]", "p95 [ms]", "max [ms]", "paper mean [ms]", "paper / ltplan"]
    has_base = any("paper_style_mean_ms" in t for t in timing)
    if has_base:
        headers += ["paper-style here, mean [ms]", "paper-style / ltplan"]
    rows = []
    for t in timing:
        row = [planner_display_name(t["planner"]), t["horizon"], f"{t['mean_ms']:.1f}", f"{t['median_ms']:.1f}",
               f"{t['p95_ms']:.1f}", f"{t['max_ms']:.1f}", f"{t['paper_mean_ms']:.0f}", f"{t['speedup_vs_paper']:.0f}x"]
        if has_base:
            row += ["-" if "paper_style_mean_ms" not in t else f"{t['paper_style_mean_ms']:.1f}",
                    f"{t['paper_style_ratio']:.0f}x" if "paper_style_ratio" in t else "-"]
        rows.append(row)
    b.append(Block("table", headers=headers, rows=rows))
    if has_base:
        b.append(Block("p", "Paper-style: the same model, cost and constraints through CasADi's Opti stack with MX "
                            "expressions, no expand, no code generation, on this machine, solving the same problems "
                            "from the same warm starts as ltplan's solver at steps spread evenly over one run "
                            "per planner and horizon (the recorded solver calls replayed; its cold first solve "
                            "left out); ltplan's times are over whole runs."))
    return b


def _closed_loop_blocks(res: PaperResults, closed: dict, figures: dict[str, str]) -> list[Block]:
    """Experiment 5: the table of closed-loop runs, the figures and the verdict on the claim."""
    b = [Block("h2", "Experiment 5: closed loop, 8-DOF vehicle with a tracking controller (the paper's future work)"),
         Block("p", "Each planner replans every 0.1 s from the measured state of the 8-DOF vehicle (Magic Formula "
                    "tyres, dynamic load transfer); a tracking NMPC on the double-track model (0.05 s, 10 nodes) turns "
                    "its reference (lateral position, course, yaw rate, speed) into the road-wheel angle and wheel "
                    "torques, within the steering angle and rate limits, the power limit and the friction ellipse. "
                    "Errors are measured at the controller rate against the latest plan; clearance is between the "
                    "8-DOF vehicle's footprint and the obstacles' footprints. " + _closed_loop_constraints_text(res)),
         Block("table", headers=["N", "planner", "SUV", "outcome", "lat. error max [m]", "lat. error RMS [m]",
                                 "yaw-rate error max [deg/s]", "peak a_y [g]", "peak LTR", "min clearance [m]",
                                 "collision", "tracker at a limit [s]", "CSV"],
               rows=[[r.horizon, r.planner_label, f"{r.cg_factor:g} h_cg",
                      r.summary["outcome"] + ("" if r.summary.get("within_road", True) else ", left the road"),
                      f"{r.metrics['lateral_error_max_m']:.2f}", f"{r.metrics['lateral_error_rms_m']:.3f}",
                      f"{math.degrees(r.metrics['yaw_rate_error_max_radps']):.2f}",
                      f"{r.metrics['peak_lat_acc_g']:.2f}", f"{r.metrics['peak_load_transfer_ratio']:.2f}",
                      ", ".join(f"{c:.2f}" for c in r.metrics["min_clearance_m"]), _fmt(r.metrics["collision"]),
                      f"{r.metrics['saturation_time_s']:.2f}", r.csv] for r in res.closed_loop])]
    for key in sorted(k for k in figures if k.startswith("fig_exp5")):
        b.append(Block("figure", f"Experiment 5, {key.split('_')[-1].replace('N', 'N = ')}: driven path (solid) "
                                 "and the plans made 1 s and 2 s earlier (dashed, dotted)", path=figures[key]))
    b.append(Block("h3", f"Verdict on the paper's claim: {closed['verdict'].upper()}"))
    b.append(Block("p", "Claim: particle and kinematic planners hand a high-CG vehicle trajectories it cannot follow "
                        "near the limit. Criterion (chosen): " + closed["criteria"] + ". " + closed["reason"]))
    for text in closed["statements"]:
        b.append(Block("p", text))
    return b


def _closed_loop_constraints_text(res: PaperResults) -> str:
    """Which constraint handling experiment 5's planners had."""
    if res.closed_loop_constraints == "soft":
        return ("The planners ran with soft constraints (road bound on the body's corners, collision and |a_y| "
                "rows relaxed by slacks with an exact L1 penalty), everything else as in the paper.")
    return "The planners ran in the paper's formulation, with hard constraints."


def _finding_notes(findings: list[dict]) -> list[tuple[int, str]]:
    """Known reasons behind findings that do not reproduce: ``(finding id, sentence)``."""
    notes = []
    for f in findings:
        n = f["numbers"]
        if f["id"] == 3 and f["verdict"] == "not reproduced":
            worst = max((v.get("max_inside_alpha_over_alpha0", 0) for v in n.values() if isinstance(v, dict)), default=0)
            notes.append((3, f"Why: the load transfer is large, but the inside tyres reach {worst:.2f} alpha0, the "
                             f"transition branch of eq. 7 (about {(worst + 4.25) / 6:.0%} of their peak force), not "
                             "the saturation corner 1.75 alpha0: the slip-angle penalty J_alpha (T = 1e4) keeps every "
                             "tyre near alpha0, so the planner steers around saturation instead of into it."))
        if f["id"] == 4 and f["verdict"] == "not reproduced":
            a, b = n["0.95 h_cg"], n["1.05 h_cg"]
            more_steer = b["peak_steer_rad"] > a["peak_steer_rad"]
            more_yaw = b["peak_yaw_rate_radps"] > a["peak_yaw_rate_radps"]
            notes.append((4, "Why: the loaded SUV transfers more load"
                             + (" and steers slightly more" if more_steer else "")
                             + (", but its peak yaw rate is lower" if not more_yaw else "")
                             + f"; the two paths differ by up to {n['max_path_difference_m']:.2f} m, so 'for the same "
                               "path' holds only approximately."))
        if f["id"] == 5 and f["verdict"] in ("not reproduced", "undecided") and n:
            ratio = float(np.median(n["ratios"]))
            notes.append((5, f"Why: the new planner's model (8 states, four tyres with load transfer, inside RK4) "
                             f"makes every function evaluation dearer (median ratio {ratio:.2f}x here, paper "
                             f"{n['paper_ratio']:.2f}x), which the paper's MATLAB overhead hid. In absolute terms it "
                             "is a few milliseconds, far inside the 0.1 s sample time."))
    return notes


