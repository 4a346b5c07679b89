"""``study.md``: the simulation study's tables, the paper's values next to ours."""

from __future__ import annotations

__all__ = ["study_markdown"]


def study_markdown(s: dict) -> str:
    """``study.md`` from the study summary (the content of study.json)."""
    g = s["geometry"]
    lines = [
        "# Point-world homing study (Liu, Pradalier, Siegwart, T-RO 2013, section VIII)",
        "",
        f"Seed {s['seed']}, {s['n_envs']} random worlds, noise: bearing std "
        f"{s['noise']['bearing_std']:g} rad, relative scale std {s['noise']['scale_rel_std']:g}.",
        f"Room {g['room']} m, {g['n_landmarks']} landmarks on the walls (sizes uniform in "
        f"{g['size_range']} m), start {g['start']}, home {g['home']}: straight line "
        f"{g['straight_line']:.2f} m. Success within {s['params']['tol']} m of home.",
        "",
        f"## Fig. 4: trajectories, gains tuned to ~{s['fig4']['target_iterations']} iterations",
        "",
        "| law | gain | iterations | converged | travelled [m] | mean abs curvature [rad/m] |",
        "|---|---|---|---|---|---|",
    ]
    for m, r in s["fig4"]["laws"].items():
        lines.append(
            f"| {m} | {r['gain']:.4g} | {r['iterations']} | {r['converged']} | "
            f"{r['travelled']:.2f} | {r['curvature']:.4f} |"
        )
    ef = s["fig4"]["error_fields"]
    lines += [
        "",
        f"Paper: {s['paper']['fig4_note']}. Error fields on a {ef['shape'][1]} x {ef['shape'][0]} "
        f"grid ({ef['grid_step']:.2f} m cells): scale error norm up to {ef['scale']['max']:.3g}, "
        f"bearing error norm up to {ef['bearing']['max']:.3g} rad.",
        "",
        "## Fig. 5: convergence (errors divided by their start value)",
        "",
        "| law | final scale | final bearing | final distance | log-distance slope [1/it] "
        "| R^2 of log-linear fit |",
        "|---|---|---|---|---|---|",
    ]
    for m, r in s["fig5"].items():
        f = r["final_normalised"]
        lines.append(
            f"| {m} | {f['scale']:.3g} | {f['bearing']:.3g} | {f['distance']:.3g} | "
            f"{r['log_distance_slope']:.4f} | {r['log_distance_r2']:.3f} |"
        )
    f6 = s["fig6"]
    lines += [
        "",
        f"## Fig. 6: SSVS, unit against true distances ({s['n_envs']} worlds)",
        "",
        "| | paper, unit | paper, true | ours, unit | ours, true |",
        "|---|---|---|---|---|",
    ]
    for key, label, fmt in (
        ("travelled", "mean travelled distance [m]", ".2f"),
        ("curvature", "mean abs curvature [rad/m]", ".4f"),
    ):
        pk = s["paper"][f"fig6_{key}"]
        lines.append(
            f"| {label} | {pk['unit']} | {pk['true']} | "
            f"{f6['unit'][key]['mean']:{fmt}} ± {f6['unit'][key]['std']:{fmt}} | "
            f"{f6['true'][key]['mean']:{fmt}} ± {f6['true'][key]['std']:{fmt}} |"
        )
    lines += [
        f"| mean iterations | - | - | {f6['unit']['iterations']['mean']:.1f} | "
        f"{f6['true']['iterations']['mean']:.1f} |",
        f"| converged | - | - | {f6['unit']['converged_fraction']:.0%} | "
        f"{f6['true']['converged_fraction']:.0%} |",
        f"| gain | - | - | {f6['unit']['gain']:.4g} | {f6['true']['gain']:.4g} |",
        "",
        f"Straight line {f6['straight_line']:.2f} m (the paper's geometry is not published; ours "
        "is above). Gains tuned once, noise-free, on the Fig. 4 world.",
        "",
        "## Fig. 7: the pure-rotation hypothesis, home at the room centre",
        "",
        f"rho: {s['fig7']['rho']}; grid {s['fig7']['shape'][1]} x {s['fig7']['shape'][0]}, "
        f"{s['fig7']['grid_step']:.2f} m cells.",
        "",
        "| inlier ratio | median smallest threshold [rad] | max [rad] | area where < 1 rad |",
        "|---|---|---|---|",
    ]
    for r, v in s["fig7"]["min_threshold"].items():
        lines.append(
            f"| {float(r):.0%} | {v['median']:.3f} | {v['max']:.3f} | "
            f"{v['area_fraction_le_1rad']:.0%} |"
        )
    lines += [
        "",
        "| threshold [rad] | mean outlier ratio | max | area with <= 20 % outliers |",
        "|---|---|---|---|",
    ]
    for t, v in s["fig7"]["outlier_ratio"].items():
        lines.append(
            f"| {t} | {v['mean']:.1%} | {v['max']:.1%} | {v['area_fraction_le_20pct']:.0%} |"
        )
    lines += ["", f"Paper: {s['paper']['fig7_note']}.", "", "Files: " + ", ".join(s["files"]), ""]
    return "\n".join(lines)
