"""iqv-identify's report: a Markdown page with the parameters, their intervals and the validation,
and PNG plots (fit vs measured velocities, residuals, the held-out tracks)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from iqv_metrics.identification.data import Record
from iqv_metrics.identification.fit import FitOptions, FitResult
from iqv_metrics.identification.validate import Validation, open_loop
from iqv_vessel_sim.model import PACKED_KEYS, PARAMETER_UNITS, VesselParams

NU_LABELS = (("u", "m/s"), ("v", "m/s"), ("r", "rad/s"))


def _plot_fit(path: Path, vessel: VesselParams, rec: Record, opts: FitOptions) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, nu = open_loop(vessel, rec, opts.input_lag)
    fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    for j, (name, unit) in enumerate(NU_LABELS):
        ax, axr = axes[j, 0], axes[j, 1]
        ax.plot(rec.t, rec.nu[:, j], lw=0.6, color="0.5", label="measured")
        ax.plot(rec.t, nu[:, j], lw=1.0, label="model, open loop")
        ax.set_ylabel(f"{name} ({unit})")
        axr.plot(rec.t, nu[:, j] - rec.nu[:, j], lw=0.6)
        axr.set_ylabel(f"residual {name} ({unit})")
    axes[0, 0].legend(loc="upper right")
    axes[0, 0].set_title(f"{rec.name}: the fitted part")
    axes[-1, 0].set_xlabel("t (s)")
    axes[-1, 1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_validation(path: Path, val: Validation, prior: Validation | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rec = val.measured
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    ax.plot(rec.eta[:, 1], rec.eta[:, 0], lw=0.8, color="0.4", label="measured")
    ax.plot(val.eta_sim[:, 1], val.eta_sim[:, 0], lw=1.0, label="identified, open loop")
    if prior is not None:
        ax.plot(prior.eta_sim[:, 1], prior.eta_sim[:, 0], lw=0.8, ls="--", label="prior, open loop")
    ax.set_xlabel("y (m, east)")
    ax.set_ylabel("x (m, north)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    ax.set_title(f"{rec.name}: held-out {val.duration:.0f} s")
    err = np.hypot(val.eta_sim[:, 0] - rec.eta[:, 0], val.eta_sim[:, 1] - rec.eta[:, 1])
    ax2.plot(rec.t, err, label="identified")
    if prior is not None:
        ax2.plot(rec.t, np.hypot(prior.eta_sim[:, 0] - rec.eta[:, 0], prior.eta_sim[:, 1] - rec.eta[:, 1]), ls="--")
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("position error (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x:.4g}"


def write_report(
    out: Path,
    vessel: VesselParams,
    result: FitResult,
    opts: FitOptions,
    fitted: Sequence[Record],
    validations: Sequence[Validation],
    prior: VesselParams | None = None,
    prior_validations: Sequence[Validation] = (),
) -> Path:
    """report.md, summary.json and the plots in ``out``; returns report.md's path."""
    out.mkdir(parents=True, exist_ok=True)
    lines = [
        f"# Identification of {vessel.name}",
        "",
        f"Records: {', '.join(r.name for r in fitted)}; fitted {sum(len(r) for r in fitted)} samples "
        f"in {result.windows} windows of {result.horizon:g} s ({result.nfev} simulations); "
        + (
            "the wrench rebuilt from the per-thruster commands through the thruster model (each one's lag)"
            if any(r.delivered for r in fitted)
            else f"input lag {opts.input_lag:g} s"
        )
        + ". Method: docs/identification.md.",
        "",
        "| parameter | unit | identified | 95 % CI | " + ("prior | " if prior else "") + "status |",
        "|---|---|---|---|" + ("---|" if prior else "") + "---|",
    ]
    for key in PACKED_KEYS:
        status = "identified" if result.identifiable[key] else f"not identifiable: {result.fixed_from[key]} kept"
        prior_cell = f"{_fmt(getattr(prior, key))} | " if prior else ""
        ci = "—" if not math.isfinite(result.ci95[key]) else f"+-{result.ci95[key]:.3g}"
        lines.append(f"| {key} | {PARAMETER_UNITS[key]} | {_fmt(result.theta[key])} | {ci} | {prior_cell}{status} |")
    lines += [
        "",
        "Simulation-error RMS over the fitted windows: "
        + ", ".join(f"{k} {v:.3g} {u}" for (k, u), v in zip(NU_LABELS, result.rms.values(), strict=True))
        + ".",
    ]
    for m in result.messages:
        lines.append(f"- {m}")
    if validations:
        lines += ["", "## Held-out validation (open loop against the recorded inputs)", ""]
        lines += ["| record | model | length (s) | position RMS (m) | max (m) | final (m) | heading RMS (deg) |"]
        lines += ["|---|---|---|---|---|---|---|"]
        rows = [("identified", v) for v in validations] + [("prior", v) for v in prior_validations]
        for label, v in rows:
            lines.append(
                f"| {v.name} | {label} | {v.duration:.1f} | {v.position_rms:.3g} | {v.position_max:.3g} | "
                f"{v.position_final:.3g} | {math.degrees(v.heading_rms):.3g} |"
            )
    plots = []
    for i, rec in enumerate(fitted):
        p = out / f"fit_{i}.png"
        _plot_fit(p, vessel, rec, opts)
        plots.append(p.name)
    for i, v in enumerate(validations):
        p = out / f"validation_{i}.png"
        _plot_validation(p, v, prior_validations[i] if i < len(prior_validations) else None)
        plots.append(p.name)
    lines += [""] + [f"![{p}]({p})" for p in plots]
    (out / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    summary = {
        "vessel": vessel.name,
        "parameters": result.theta,
        "ci95": {k: (v if math.isfinite(v) else None) for k, v in result.ci95.items()},
        "identifiable": result.identifiable,
        "fit_rms": result.rms,
        "validation": [v.as_dict() for v in validations],
        "prior_validation": [v.as_dict() for v in prior_validations],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return out / "report.md"
