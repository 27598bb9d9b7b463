"""The case studies' tables on the terminal (the studies themselves are in :mod:`madl.studies`)."""

from __future__ import annotations

from rich.table import Table
from rich.text import Text

from madl.cli.common import out

__all__ = ["STUDIES", "DEFAULT_LINK_MODELS", "compare_table", "print_obstacle_study", "print_vibration_study"]

STUDIES = {
    "paper-case1": "case study 1 (section 4.1): minimum effort, MADL for rigid, linear and nonlinear links",
    "paper-case2": "case study 2 (section 4.2): minimum vibration against minimum effort, linear and nonlinear links",
    "paper-case3": "case study 3 (section 4.3): MADL with and without the obstacle, and its dependence on eta and rho0",
    "flexibility": "case 1 sweep: touch and feasible MADL against the links' EI, 50..5000 N·m² log-spaced (8 points)",
    "payload-time": "case 1 sweep: touch and feasible MADL against the manoeuvre time tf, 1.2..4 s (8 points)",
}
DEFAULT_LINK_MODELS = {"paper-case1": "rigid,linear,nonlinear", "paper-case2": "linear,nonlinear",
                       "paper-case3": "rigid,linear,nonlinear", "flexibility": "rigid,linear,nonlinear",
                       "payload-time": "rigid,linear,nonlinear"}


def _fmt(v, spec=".4g"):
    return "—" if v is None else format(v, spec)


def _feasible_cell(r: dict) -> str:
    """The feasible MADL, its search when it is the continuation, and '≥' when it is a lower bound only."""
    if r.get("feasible_kg") is None:
        return "—" if r.get("feasible_status") is None else f"none ({r['feasible_status']})"
    text = _fmt(r["feasible_kg"])
    if r.get("feasible_status") == "failed_solve":
        text = f"≥ {text}"
    if r.get("feasible_search") == "continuation":
        text += " (continuation)"
    return text


def extremals_table(comparison) -> Table:
    """``madl payload --compare-extremals``: the two extremals at every payload where either was solved."""
    from madl.payload.extremals import Side

    def cell(a):
        if a is None:
            return "—"
        return f"{a.cost:.9g} ({a.max_torque_ratio:.4f}{'' if a.allowed else ', not allowed'})"

    verdict = {Side.START: "the start's", Side.OTHER: "the other"}
    found = "neither everywhere" if comparison.cheapest is None else verdict[comparison.cheapest]
    table = Table("payload [kg]", "start's extremal: J (ratio)", "across the fold: J (ratio)", "cheaper", "not compared",
                  title=f"two extremals compared: the cheaper at every payload: {found} ({comparison.solves} solves, "
                        f"{comparison.time_s:.1f} s in all)")
    for row in comparison.rows:
        cheaper = ("same solution" if row.same else "tie" if row.tie
                   else "—" if row.cheaper is None else verdict[row.cheaper])
        table.add_row(f"{row.payload_kg:.5g}", cell(row.start), cell(row.other), cheaper, Text(row.missing or ""))
    return table


def compare_table(summary: dict, title: str) -> Table:
    table = Table("link model", "touch MADL [kg]", "binding", "cost at MADL", "peak ratio", "peak tip defl. [mm]",
                  "feasible MADL [kg]", "extremal", "solves", "time [s]", title=title)
    for r in summary["rows"]:
        binding = "—" if r["touch_binding_actuator"] is None else f"{r['touch_binding_actuator']} @ {r['touch_binding_time_s']:.2f} s"
        if r.get("touch_status") == "failed_solve":
            binding = "failed solve above (not a bound)"
        elif r.get("touch_status") == "branch_end":
            fold = r["touch_branch_ends"][-1]["payload_kg"] if r.get("touch_branch_ends") else None
            binding = f"extremal ends at a fold ({_fmt(fold)} kg; not a bound)"
        table.add_row(r["link_model"], _fmt(r["touch_kg"]), binding, _fmt(r["cost_at_touch"]),
                      _fmt(r["peak_torque_ratio"], ".3f"),
                      _fmt(None if r["peak_tip_deflection_m"] is None else 1e3 * r["peak_tip_deflection_m"], ".3g"),
                      _feasible_cell(r), r.get("touch_extremal") or "—", str(r["touch_solves"]),
                      f"{r['touch_time_s']:.1f}")
    return table


def print_obstacle_study(summary: dict, cfg) -> None:
    av = cfg.task.avoidance
    table = Table("links", "MADL without [kg]", "MADL with obstacle [kg]", "binding (with)", "min clearance [m]",
                  "closest part", title=f"{cfg.name}: touch MADL, eta = {av.eta:g}, rho0 = {av.rho0:g} m, "
                                        f"base: {av.base.value}")
    for r in summary["rows"]:
        table.add_row(r["link_model"], _fmt(r["madl_without_kg"]), _fmt(r["madl_with_kg"]), Text(str(r["binding_with"])),
                      _fmt(r["min_clearance_m"], ".3f"), Text(str(r["closest_part"])))
    out.print(table)
    if summary["sweep"]:
        st = Table("base", "eta", "rho0 [m]", "rigid MADL [kg]", "binding", "min clearance [m]",
                   title="rigid touch MADL against the potential's parameters")
        for r in summary["sweep"]:
            st.add_row(r["base"], f"{r['eta']:g}", f"{r['rho0']:g}", _fmt(r["madl_kg"]), Text(str(r["binding"])),
                       _fmt(r["min_clearance_m"], ".3f"))
        out.print(st)


def print_vibration_study(summary: dict, cfg) -> None:
    table = Table("links", "cost", "½∫uᵀu", "peak defl. [mm]", "RMS defl. [mm]", "E_f peak, mean [J]",
                  "E_f after [J]", "ratio", title=f"{cfg.name}: vibration, bounds not imposed, {cfg.payload.mass:g} kg "
                                                   "payload (deflections: link 1/link 2)")

    def mm(values):
        return "—" if values is None else "/".join(f"{1e3 * v:.2g}" for v in values)

    for r in summary["rows"]:
        energy = "—" if not r["success"] else f"{r['peak_flexural_energy_J']:.3g}, {r['mean_flexural_energy_J']:.3g}"
        table.add_row(r["link_model"], r["cost_preset"] if r["success"] else f"{r['cost_preset']} ({r['status']})",
                      _fmt(r.get("effort")), mm(r.get("peak_tip_deflection_m")), mm(r.get("rms_tip_deflection_m")),
                      energy, _fmt(r.get("residual_flexural_energy_J"), ".1e"), _fmt(r["max_torque_ratio"], ".3g"))
    out.print(table)
