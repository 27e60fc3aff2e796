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
from kctrack.io_utils import atomic_write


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
) -> Path:
    """What a run did, without a truth: joint angles, pixels used and residuals per frame.

    ``keypoint_residuals`` maps a camera name to its median keypoint residual
    [px] per step (NaN where it had none): drawn in a fourth panel.
    ``pixel_residuals``, the same for the pixels, replaces the median over all
    cameras (``residuals``) in the third.
    """
    path = Path(path)
    rows = 4 if keypoint_residuals else 3
    fig, axes = plt.subplots(
        rows,
        1,
        figsize=(9, 2 + 2 * rows),
        sharex=True,
        gridspec_kw={"height_ratios": [3] + [1] * (rows - 1)},
    )
    ax = axes[0]
    for k, name in enumerate(joint_names):
        ax.plot(
            table.frames,
            np.degrees(table.joints[:, k]),
            lw=1,
            label=name if len(joint_names) <= 12 else None,
        )
    ax.set_ylabel("joint angles [deg]")
    if len(joint_names) <= 12:
        ax.legend(fontsize=7, ncol=3)
    ax.grid(alpha=0.3)
    steps = table.frames[1:]
    axes[1].plot(steps, pixels_used, "k.-", lw=1)
    axes[1].set_ylabel("pixels used")
    axes[1].grid(alpha=0.3)
    if pixel_residuals:
        for name, values in pixel_residuals.items():
            axes[2].semilogy(
                steps, np.maximum(np.asarray(values, float), 1e-9), ".-", lw=1, label=name
            )
        axes[2].legend(fontsize=7, ncol=4)
    else:
        axes[2].semilogy(steps, np.maximum(np.asarray(residuals, float), 1e-9), "k.-", lw=1)
    axes[2].set_ylabel("median pixel\nresidual [px]")
    axes[2].grid(alpha=0.3, which="both")
    if keypoint_residuals:
        for name, values in keypoint_residuals.items():
            axes[3].plot(steps, values, ".-", lw=1, label=name)
        axes[3].set_ylabel("median keypoint\nresidual [px]")
        axes[3].legend(fontsize=7, ncol=4)
        axes[3].grid(alpha=0.3)
        poor = poorly_fitted(keypoint_residuals)
        for k in np.flatnonzero(poor):
            for ax in axes:
                ax.axvspan(steps[k] - 0.5, steps[k] + 0.5, color="tab:red", alpha=0.15, lw=0)
        if poor.any():
            title = (title + "; " if title else "") + (
                f"{int(poor.sum())} frame(s) fitted poorly (shaded: a camera's keypoint "
                "residual over twice its median)"
            )
    axes[-1].set_xlabel("frame")
    if title:
        fig.suptitle(title, fontsize=10)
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
