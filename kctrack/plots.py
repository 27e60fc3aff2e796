"""Figures: tracked against true joint angles, and tracking errors over time."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from kctrack.evaluation import pose_errors  # noqa: E402
from kctrack.io.pose_table import PoseTable  # noqa: E402
from kctrack.outputs import atomic_write


def plot_tracking(
    path: str | Path,
    joint_names: Sequence[str],
    truth: PoseTable,
    estimates: Mapping[str, PoseTable],
    joints: Sequence[str] | None = None,
    fps: float = 30.0,
    title: str = "",
) -> Path:
    """Estimated vs true angles for a few joints, and the RMS joint error per frame.

    ``estimates`` maps a label (for example "iterative", "linear") to poses.
    """
    path = Path(path)
    joints = list(joints or _most_moving(joint_names, truth, 4))
    fig, axes = plt.subplots(len(joints) + 1, 1, figsize=(8, 1.9 * (len(joints) + 1)), sharex=True)
    t = truth.frames / fps
    colors = ["tab:blue", "tab:red", "tab:green", "tab:purple"]
    for ax, name in zip(axes, joints, strict=False):
        k = list(joint_names).index(name)
        ax.plot(t, np.degrees(truth.joints[:, k]), "k-", lw=2.5, alpha=0.35, label="true")
        for (label, est), color in zip(estimates.items(), colors, strict=False):
            ax.plot(est.frames / fps, np.degrees(est.joints[:, k]), "--", color=color, label=label)
        ax.set_ylabel(f"{name}\n[deg]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    ax = axes[-1]
    for (label, est), color in zip(estimates.items(), colors, strict=False):
        err = pose_errors(truth, est)
        rms = np.degrees(np.sqrt(np.mean(err.joints**2, axis=1)))
        ax.semilogy(
            err.frames / fps, np.maximum(rms, 1e-6), color=color, label=f"{label} RMS error"
        )
    ax.set_ylabel("joint error\n[deg]", fontsize=8)
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, path.parent, path.name, dpi=110)


def plot_track_report(
    path: str | Path,
    joint_names: Sequence[str],
    table: PoseTable,
    pixels_used: Sequence[int],
    residuals: Sequence[float],
    title: str = "",
    keypoint_residuals: dict[str, Sequence[float]] | None = None,
    pixel_residuals: dict[str, Sequence[float]] | None = None,
    keypoint_table: tuple[Sequence[str], np.ndarray] | None = None,
) -> Path:
    """What a run did, without a truth: where it fits poorly, and how the body moved.

    Panels, top to bottom: with ``keypoint_table`` (names, ``(K, F)`` median
    keypoint residual [px] per keypoint and step over the cameras), a map of
    which keypoints fit poorly when; ``keypoint_residuals`` (camera name ->
    median keypoint residual per step) per camera; ``pixel_residuals`` (the
    same for the displacements; else ``residuals``, their median over all
    cameras); the pixels used; the six joint angles that move most. Steps
    where a camera's keypoint residual is over twice its median are shaded,
    and the title names the worst keypoints, camera and images.
    """
    path = Path(path)
    panels = ["map"] if keypoint_table is not None else []
    panels += ["cameras"] if keypoint_residuals else []
    panels += ["pixels", "used", "angles"]
    heights = {"map": 3.0, "cameras": 1.4, "pixels": 1.2, "used": 0.9, "angles": 2.2}
    fig, axes = plt.subplots(
        len(panels),
        1,
        figsize=(10, 1.3 * sum(heights[p] for p in panels) + 0.8),
        sharex=True,
        gridspec_kw={"height_ratios": [heights[p] for p in panels]},
    )
    ax_of = dict(zip(panels, np.atleast_1d(axes), strict=True))
    steps = table.frames[1:]
    notes = []
    if keypoint_table is not None:
        names, values = keypoint_table
        ax = ax_of["map"]
        values = np.asarray(values, float)
        top = 3.0 * np.nanmedian(values) if np.isfinite(values).any() else 1.0
        extent = (steps[0] - 0.5, steps[-1] + 0.5, len(names) - 0.5, -0.5) if len(steps) else None
        shown = ax.imshow(values, aspect="auto", cmap="magma_r", vmin=0, vmax=top, extent=extent)
        ax.set_yticks(range(len(names)), names, fontsize=6)
        ax.set_ylabel("keypoint residual\n[px, median\nover cameras]", fontsize=8)
        fig.colorbar(shown, ax=ax, pad=0.01, fraction=0.03)
        with np.errstate(all="ignore"):
            typical = np.nanmedian(values, axis=1)
        worst = [
            k for k in np.argsort(-np.nan_to_num(typical, nan=-1.0))[:3] if np.isfinite(typical[k])
        ]
        if worst:
            notes.append(
                "worst keypoints " + ", ".join(f"{names[k]} {typical[k]:.0f} px" for k in worst)
            )
    if keypoint_residuals:
        ax = ax_of["cameras"]
        typical = {}
        for name, values in keypoint_residuals.items():
            ax.plot(steps, values, ".-", lw=1, ms=3, label=name)
            v = np.asarray(values, float)
            typical[name] = np.nanmedian(v) if np.isfinite(v).any() else np.nan
        ax.set_ylabel("keypoint residual\nper camera [px]", fontsize=8)
        ax.legend(fontsize=7, ncol=6, loc="upper right")
        ax.grid(alpha=0.3)
        known = {n: t for n, t in typical.items() if np.isfinite(t)}
        if known:
            name = max(known, key=known.get)
            notes.append(f"worst camera {name} ({known[name]:.0f} px median)")
        poor = poorly_fitted(keypoint_residuals)
        for k in np.flatnonzero(poor):
            for ax in ax_of.values():
                ax.axvspan(steps[k] - 0.5, steps[k] + 0.5, color="tab:red", alpha=0.12, lw=0)
        if poor.any():
            shown_steps = ", ".join(str(int(steps[k])) for k in np.flatnonzero(poor)[:8])
            more = " ..." if poor.sum() > 8 else ""
            notes.append(f"{int(poor.sum())} image(s) fitted poorly, shaded: {shown_steps}{more}")
    ax = ax_of["pixels"]
    if pixel_residuals:
        for name, values in pixel_residuals.items():
            v = np.maximum(np.asarray(values, float), 1e-9)
            ax.semilogy(steps, v, ".-", lw=1, ms=3, label=name)
        ax.legend(fontsize=7, ncol=6, loc="upper right")
    else:
        ax.semilogy(steps, np.maximum(np.asarray(residuals, float), 1e-9), "k.-", lw=1)
    ax.set_ylabel("displacement\nresidual [px]", fontsize=8)
    ax.grid(alpha=0.3, which="both")
    ax = ax_of["used"]
    ax.plot(steps, pixels_used, "k.-", lw=1, ms=3)
    ax.set_ylabel("pixels used", fontsize=8)
    ax.grid(alpha=0.3)
    ax = ax_of["angles"]
    moving = _most_moving(joint_names, table, 6)
    for name in moving:
        k = list(joint_names).index(name)
        ax.plot(table.frames, np.degrees(table.joints[:, k]), lw=1.2, label=name)
    ax.set_ylabel("the 6 joint angles\nthat move most [deg]", fontsize=8)
    ax.legend(fontsize=7, ncol=3, loc="upper right")
    ax.grid(alpha=0.3)
    ax.set_xlabel("image")
    heading = "\n".join(t for t in (title, "; ".join(notes)) if t)
    if heading:
        fig.suptitle(heading, fontsize=9)
    return save_figure(fig, path.parent, path.name)


def poorly_fitted(keypoint_residuals: Mapping[str, Sequence[float]]) -> np.ndarray:
    """Steps where some camera's median keypoint residual exceeds twice its own median."""
    poor = None
    for values in keypoint_residuals.values():
        v = np.asarray(values, float)
        typical = np.nanmedian(v) if np.isfinite(v).any() else np.nan
        bad = np.isfinite(v) & (v > 2.0 * typical)
        poor = bad if poor is None else poor | bad
    return poor if poor is not None else np.zeros(0, bool)


def save_figure(fig: plt.Figure, folder: str | Path, name: str, dpi: int = 100) -> Path:
    """Lay out ``fig``, write it as ``folder/name`` (folders made as needed), close it."""
    path = Path(folder) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    try:
        with atomic_write(path, "wb") as handle:
            fig.savefig(handle, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path


def _most_moving(joint_names: Sequence[str], truth: PoseTable, count: int) -> list[str]:
    spread = np.ptp(truth.joints, axis=0) if len(truth.frames) else np.zeros(len(joint_names))
    order = np.argsort(-spread)[:count]
    return [joint_names[k] for k in sorted(order)]
