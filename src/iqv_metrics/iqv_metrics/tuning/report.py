"""The report of a tuning directory: Markdown and PNG plots.

Reads DIR/summary.json, DIR/heldout.json, DIR/scenarios.json (written by
iqv-tune after the search) and the study (DIR/study.journal), and writes
DIR/report.md with plots in DIR/plots/: the objective history, the
parameter importances, the paired held-out comparison of the tuned and the
paper's gains, and both on the paper's scenarios. ``compare_heldout`` writes
the paired comparison of two tunings (e.g. tuned IQV vs tuned CL) that share
a held-out campaign.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from iqv_metrics.tuning.bounds import bound_lines
from iqv_metrics.tuning.gains_file import baseline_label

#: Held-out columns reported, with their label and unit.
HELDOUT_COLUMNS = (
    ("cost", "run cost (objective term)", "-"),
    ("RMS_e", "RMS ‖e‖", "m"),
    ("MIAC_tu", "MIAC τu", "N"),
    ("MIAC_tr", "MIAC τr", "N m"),
    ("time_above_tau_u", "time above the τu limit", "s"),
    ("time_above_tau_r", "time above the τr limit", "s"),
)
BOOTSTRAP_SAMPLES = 2000


def _load(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    return f"{float(v):.{digits}g}"


def _column(records: Sequence[Mapping[str, Any]], key: str, ok_only: bool) -> np.ndarray:
    vals = [r.get(key) if (not ok_only or not r["diverged"]) else None for r in records]
    return np.array([np.nan if v is None else float(v) for v in vals], dtype=float)


def paired_difference(a: np.ndarray, b: np.ndarray, seed: int = 0) -> tuple[float, float, float, int, int]:
    """Median of b - a over the runs where both are finite, its bootstrap 95 % interval, #(b < a), n."""
    mask = np.isfinite(a) & np.isfinite(b)
    d = (b - a)[mask]
    if d.size == 0:
        return math.nan, math.nan, math.nan, 0, 0
    rng = np.random.default_rng(seed)
    boots = np.median(rng.choice(d, size=(BOOTSTRAP_SAMPLES, d.size), replace=True), axis=1)
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return float(np.median(d)), float(lo), float(hi), int(np.sum(d < 0)), int(d.size)


def heldout_table(records: Mapping[str, Sequence[Mapping[str, Any]]], a: str, b: str) -> list[str]:
    """Markdown rows: per metric, mean/p95 of a and b and the paired difference b - a."""
    ra, rb = records[a], records[b]
    lines = [
        f"| metric | unit | {a} mean | {a} p95 | {b} mean | {b} p95 |"
        f" median paired {b} - {a} [95 % CI] | {b} lower in |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for key, label, unit in HELDOUT_COLUMNS:
        ok_only = key != "cost"  # a diverged run has no metrics; its cost is the penalty
        xa, xb = _column(ra, key, ok_only), _column(rb, key, ok_only)
        if not (np.isfinite(xa).any() or np.isfinite(xb).any()):
            continue
        med, lo, hi, better, n = paired_difference(xa, xb)
        stats = []
        for x in (xa, xb):
            f = x[np.isfinite(x)]
            stats += [_fmt(np.mean(f)) if f.size else "-", _fmt(np.percentile(f, 95)) if f.size else "-"]
        lines.append(
            f"| {label} | {unit} | {' | '.join(stats)} | {_fmt(med)} [{_fmt(lo)}, {_fmt(hi)}] | {better}/{n} runs |"
        )
    da = sum(r["diverged"] for r in ra)
    db = sum(r["diverged"] for r in rb)
    lines.append(f"| diverged runs | - | {da}/{len(ra)} | | {db}/{len(rb)} | | | |")
    return lines


def verdict(records: Mapping[str, Sequence[Mapping[str, Any]]], a: str, b: str) -> str:
    """One sentence: divergences of a and b, and b - a in RMS ||e|| over the runs where both converged."""
    ra, rb = records[a], records[b]
    da, db = sum(r["diverged"] for r in ra), sum(r["diverged"] for r in rb)
    med, lo, hi, better, n = paired_difference(_column(ra, "RMS_e", True), _column(rb, "RMS_e", True))
    text = f"On the held-out runs {a} diverges in {da} of {len(ra)} runs and {b} in {db} of {len(rb)}."
    if n:
        text += (
            f" Where both converge ({n} runs), {b} minus {a} in RMS ‖e‖ has median {_fmt(med, 3)} m"
            f" (95 % interval {_fmt(lo, 3)} to {_fmt(hi, 3)} m); {b} is lower in {better} of them."
        )
    return text


def _plot_history(
    trials: list[dict[str, Any]], baseline: float | None, path: Path, label: str = "the paper's gains"
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = np.array([t["number"] for t in trials])
    v = np.array([t["value"] for t in trials])
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.scatter(n, v, s=14, color="tab:blue", alpha=0.6, label="trial")
    ax.step(n, np.minimum.accumulate(v), where="post", color="tab:red", label="best so far")
    if baseline is not None:
        ax.axhline(baseline, color="k", ls="--", lw=1, label=label.removeprefix("the "))
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("training objective")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_importances(imp: Mapping[str, float], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(imp)[::-1]
    fig, ax = plt.subplots(figsize=(6, 0.35 * len(names) + 1.2))
    ax.barh(names, [imp[k] for k in names], color="tab:green")
    ax.set_xlabel("importance (PED-ANOVA, share of the objective's variation)")
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_paired(
    records: Mapping[str, Sequence[Mapping[str, Any]]], a: str, b: str, path: Path, penalty: float
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ca, cb = _column(records[a], "cost", False), _column(records[b], "cost", False)
    fig, ax = plt.subplots(figsize=(4.6, 4.4))
    lo = max(min(np.nanmin(ca), np.nanmin(cb)) * 0.8, 1e-3)
    hi = max(np.nanmax(ca), np.nanmax(cb)) * 1.25
    ax.plot([lo, hi], [lo, hi], color="k", lw=0.8)
    ax.scatter(ca, cb, s=18, color="tab:purple")
    ax.axvline(penalty, color="tab:red", lw=0.6, ls=":")
    ax.axhline(penalty, color="tab:red", lw=0.6, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel(f"run cost, {a}")
    ax.set_ylabel(f"run cost, {b}")
    ax.set_title("held-out runs (below the diagonal: tuned better;\ndotted: the divergence penalty)", fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_scenarios(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    labels = list(dict.fromkeys(r["gains"] for r in rows))
    keys = (("RMS_e", "RMS ||e|| (m)"), ("MIAC_tu", "MIAC tau_u (N)"), ("MIAC_tr", "MIAC tau_r (N m)"))
    fig, axes = plt.subplots(1, len(keys), figsize=(11, 3.6))
    x = np.arange(len(scenarios))
    w = 0.8 / len(labels)
    for ax, (key, title) in zip(axes, keys, strict=True):
        for j, lab in enumerate(labels):
            vals = []
            for s in scenarios:
                r = next(r for r in rows if r["scenario"] == s and r["gains"] == lab)
                vals.append(np.nan if r["diverged"] else float(r.get(key, np.nan)))
            ax.bar(x + (j - (len(labels) - 1) / 2) * w, vals, w, label=lab)
        ax.set_xticks(x, [s.replace("_", "\n", 1) for s in scenarios], fontsize=7)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def importances(study: Any) -> dict[str, float]:
    """optuna.importance with the PED-ANOVA evaluator (needs no scikit-learn); {} when too few trials."""
    import optuna

    try:
        return dict(
            optuna.importance.get_param_importances(study, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
        )
    except (ValueError, RuntimeError):
        return {}


def _mode_cells(m: Mapping[str, Any] | None) -> str:
    """growth (1/s) | period (s) | part | case, of a slowest-mode record (stability.CaseMode.as_dict)."""
    if not m:
        return "- | - | - | -"
    if m.get("growth_per_s") is None:
        return f"no operating point | - | - | {m.get('case', '-')}"
    period = "-" if m.get("period_s") is None else f"{m['period_s']:.1f}"
    return f"{m['growth_per_s']:+.5f} | {period} | {m.get('label') or '-'} | {m.get('case', '-')}"


def stability_lines(s: Mapping[str, Any]) -> list[str]:
    """The report's section on the linearised loop: both gain sets, then each incumbent of the search."""
    if "modes" not in s:
        return []  # a summary written before the stability check existed
    lines = [
        "## The linearised loop: slowest mode",
        "",
        f"`iqv-analyze`'s linearisation (docs/analysis.md) on a straight path without disturbance or current, for the"
        f" nominal model and each model-error draw of the training runs; the slowest mode is the one with the"
        f" largest growth rate Re(lambda) over those cases (> 0 grows). Guard: {s['stability_text']}.",
        "",
        "| gains | growth (1/s) | period (s) | part | case | nominal model (1/s) |",
        "|---|---:|---:|---|---|---:|",
    ]
    for label, modes in s["modes"].items():
        worst = max(modes, key=lambda m: math.inf if m["growth_per_s"] is None else m["growth_per_s"])
        nominal = next(m for m in modes if m["case"] == "nominal")
        nom = "-" if nominal["growth_per_s"] is None else f"{nominal['growth_per_s']:+.5f}"
        lines.append(f"| {label} | {_mode_cells(worst)} | {nom} |")
    lines += [
        "",
        "Each trial that improved on the best before it (its objective after the guard, and before):",
        "",
        "| trial | objective | unguarded | growth (1/s) | period (s) | part | case |",
        "|---:|---:|---:|---:|---:|---|---|",
    ]
    for inc in s["incumbents"]:
        lines.append(
            f"| {inc['trial']} | {_fmt(inc['objective'])} | {_fmt(inc.get('unguarded_objective'))} |"
            f" {_mode_cells(inc.get('slowest_mode'))} |"
        )
    return lines + [""]


def write_report(out_dir: Path) -> Path:
    """DIR/report.md and DIR/plots/*.png from a finished tuning directory."""
    from iqv_metrics.tuning.study import iter_trials, load_study

    summary = _load(out_dir / "summary.json")
    held = _load(out_dir / "heldout.json")
    scen = _load(out_dir / "scenarios.json")
    study = load_study(out_dir, summary["name"])
    plots = out_dir / "plots"
    plots.mkdir(exist_ok=True)
    trials = [{"number": t.number, "value": float(t.value), **t.user_attrs} for t in iter_trials(study)]
    name = baseline_label(summary["controller_type"], summary["paper_gains"])  # the paper's, or another baseline
    short = "paper" if name == "the paper's gains" else "baseline"
    _plot_history(trials, summary.get("baseline_train_objective"), plots / "objective_history.png", name)
    imp = importances(study)
    if imp:
        _plot_importances(imp, plots / "importances.png")
    _plot_paired(held, "paper", "tuned", plots / "heldout_paired.png", summary["objective"]["diverged_penalty"])
    if scen:  # a tuning file may list no scenarios (scenarios: [])
        _plot_scenarios(scen, plots / "paper_scenarios.png")

    s = summary
    hp, ht = s["heldout_objective"]["paper"], s["heldout_objective"]["tuned"]
    lines = [
        f"# Tuning {s['name']}: {s['controller_type'].upper()} on {s['vessel']}",
        "",
        s.get("description", ""),
        "",
        f"Regenerate (search, held-out check and this report): `{s['command']}`.",
        "",
        f"- Search: Optuna {s['sampler'].upper()}, seed {s['seed']}, {s['trials']} trials in batches of {s['batch']}"
        f" ({s['runs_per_trial']} training runs of {s['train_duration']:g} s each per trial).",
        f"- Training campaign `{s['train_campaign']}` (seed {s['train_seed']}); held-out: the same conditions with"
        f" seed {s['heldout_seed']}, {s['heldout_runs']} runs.",
        f"- Objective: {s['objective_text']}.",
        f"- Wall time of the search: {s['search_seconds']:.0f} s for {s['trials_ran']} trials"
        f" ({s['trials_per_second']:.3g} trials/s) with {s['workers']}.",
        "",
        "## Result",
        "",
        f"Held-out objective: {name.removeprefix('the ')} **{_fmt(hp)}**, tuned **{_fmt(ht)}**"
        f" ({_fmt(100.0 * (hp - ht) / hp, 3)} % lower); training objective:"
        f" {short} {_fmt(s.get('baseline_train_objective'))},"
        f" tuned {_fmt(s['best_train_objective'])} (trial {s['best_trial']}).",
        "",
        verdict(held, "paper", "tuned"),
        "",
        f"| gain | range | scale | {short} | tuned |",
        "|---|---|---|---:|---:|",
    ]
    for g in s["space"]:
        lines.append(
            f"| {g['name']} | [{_fmt(g['low'])}, {_fmt(g['high'])}] | {'log' if g['log'] else 'linear'}"
            f" | {_fmt(s['paper_gains'].get(g['name']))} | {_fmt(s['tuned_gains'][g['name']])} |"
        )
    for k, v in s["fixed"].items():
        lines.append(f"| {k} | fixed | | {_fmt(s['paper_gains'].get(k))} | {_fmt(v)} |")
    lines += [
        "",
        "The tuned gains are in `gains.yaml` (the controller node's params file; its `gains:` line is a"
        " scenario's `controller.gains`).",
        "",
        *stability_lines(s),
        *bound_lines(s, name),
        f"## Held-out campaign: tuned vs {name.removeprefix('the ')}, paired run by run",
        "",
        "Means and 95th percentiles over the runs that did not diverge (the run cost over all runs, a diverged run"
        f" costing the penalty); the paired difference is tuned minus {short} over runs where both are defined, with a"
        " bootstrap 95 % interval of its median.",
        "",
        *heldout_table(held, "paper", "tuned"),
        "",
        "![held-out paired costs](plots/heldout_paired.png)",
        "",
        "## Search",
        "",
        "![objective history](plots/objective_history.png)",
        "",
    ]
    if imp:
        lines += [
            "Parameter importances (optuna.importance, PED-ANOVA evaluator):",
            "",
            "| gain | importance |",
            "|---|---:|",
        ]
        lines += [f"| {k} | {v:.3f} |" for k, v in imp.items()]
        lines += ["", "![importances](plots/importances.png)", ""]
    lines += [
        "## The paper's scenarios (full duration)",
        "",
        "| scenario | gains | RMS ‖e‖ (m) | MIAC τu (N) | MIAC τr (N m) | time above τ limits (s) | run cost |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in scen:
        if r["diverged"]:
            what = "rejected" if r.get("rejected") else f"diverged at {_fmt(r.get('diverged_at'))} s"
            lines.append(f"| {r['scenario']} | {r['gains']} | {what} | | | | {_fmt(r['cost'])} |")
            continue
        t_sat = r.get("time_above_tau_u", 0.0) + r.get("time_above_tau_r", 0.0)
        lines.append(
            f"| {r['scenario']} | {r['gains']} | {_fmt(r['RMS_e'])} | {_fmt(r['MIAC_tu'])} |"
            f" {_fmt(r['MIAC_tr'])} | {_fmt(t_sat)} | {_fmt(r['cost'])} |"
        )
    lines += ["", "![paper scenarios](plots/paper_scenarios.png)" if scen else "(no scenarios listed)", ""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def compare_heldout(dir_a: Path, dir_b: Path) -> str:
    """Markdown: two tunings' tuned gains on their shared held-out campaign, paired run by run (b - a)."""
    sa, sb = _load(dir_a / "summary.json"), _load(dir_b / "summary.json")
    for key in ("heldout_campaign_file", "heldout_seed", "heldout_runs", "objective"):
        if sa[key] != sb[key]:
            raise ValueError(
                f"{dir_b}: {key} differs from {dir_a}'s ({sb[key]!r} vs {sa[key]!r}): not a paired comparison"
            )
    ha, hb = _load(dir_a / "heldout.json"), _load(dir_b / "heldout.json")
    la, lb = f"{sa['controller_type']} tuned", f"{sb['controller_type']} tuned"
    records = {
        la: ha["tuned"],
        lb: hb["tuned"],
        f"{sa['controller_type']} paper": ha["paper"],
        f"{sb['controller_type']} paper": hb["paper"],
    }
    oa, ob = sa["heldout_objective"]["tuned"], sb["heldout_objective"]["tuned"]
    winner = la if oa < ob else lb
    lines = [
        f"### {sa['vessel']}: {la} ({sa['name']}) vs {lb} ({sb['name']})"
        f" on the same {sa['heldout_runs']} held-out runs",
        "",
        f"Held-out objective: {la} {_fmt(oa)}, {lb} {_fmt(ob)}; paper's gains: {sa['controller_type']} "
        f"{_fmt(sa['heldout_objective']['paper'])}, {sb['controller_type']} {_fmt(sb['heldout_objective']['paper'])}."
        f" Lower is better: **{winner}**.",
        "",
        verdict(records, la, lb),
        "",
        *heldout_table(records, la, lb),
        "",
    ]
    return "\n".join(lines)
