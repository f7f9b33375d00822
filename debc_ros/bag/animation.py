# Copyright 2026 The debc_ros Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The arm and its reference moving, as a GIF for the report: what RViz2 would show, from a bag.

Drawn in the arm's plane, (y, z) of base_link (debc_ros.core.description): phi = 0 hangs down,
the payload's path of the last half second trails behind it. Frames are taken at FRAME_RATE of
plant time and played back at that rate: the GIF runs in real time.
"""

from __future__ import annotations

from pathlib import Path

from debc_ros.core.description import in_plane
import numpy as np

__all__ = ['FRAME_RATE', 'frame_times', 'write_arm_gif']

FRAME_RATE = 20.0      # frames per second of plant time, and of playback
SPAN = 3.0             # s of the run shown, from its start: the transient and two periods
TRAIL = 0.5            # s of the payload's path drawn behind it


def frame_times(t: np.ndarray, span: float = SPAN) -> np.ndarray:
    """Return the index into t of every frame: the samples nearest k / FRAME_RATE, k >= 0."""
    end = min(float(t[-1]), t[0] + span)
    wanted = t[0] + np.arange(0.0, end - t[0] + 1e-9, 1.0 / FRAME_RATE)
    return np.unique(np.clip(np.searchsorted(t, wanted - 1e-9), 0, len(t) - 1))


def write_arm_gif(path: Path, t: np.ndarray, q: np.ndarray, q_d: np.ndarray,
                  title: str = '') -> Path:
    """Write the animation of q (arm) against q_d (reference) over the run's first SPAN s."""
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.figure import Figure

    frames = frame_times(t)
    y, z = in_plane(q[:, 0], q[:, 1])
    y_d, z_d = in_plane(q_d[:, 0], q_d[:, 1])
    reach = 1.1 * float(max(np.max(q[frames, 1]), np.max(q_d[frames, 1])))
    fig = Figure(figsize=(3.6, 3.6))
    ax = fig.subplots()
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect('equal')
    ax.set_xlabel('y (m)')
    ax.set_ylabel('z (m)')
    ax.grid(True, alpha=0.3)
    ax.plot([0.0], [0.0], 's', color='0.4', markersize=8)
    ghost, = ax.plot([], [], '--', color='C0', alpha=0.6, linewidth=2, label='reference')
    ghost_tip, = ax.plot([], [], 'o', color='C0', alpha=0.4, markersize=12)
    trail, = ax.plot([], [], '-', color='C1', alpha=0.5, linewidth=1)
    arm, = ax.plot([], [], '-', color='0.3', linewidth=4, label='arm')
    payload, = ax.plot([], [], 'o', color='C1', markersize=12)
    label = ax.text(0.02, 0.98, '', transform=ax.transAxes, va='top', fontsize=8)
    ax.legend(loc='lower right', fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    trail_samples = max(1, int(np.searchsorted(t, t[0] + TRAIL)))

    def draw(k: int) -> tuple:
        ghost.set_data([0.0, y_d[k]], [0.0, z_d[k]])
        ghost_tip.set_data([y_d[k]], [z_d[k]])
        arm.set_data([0.0, y[k]], [0.0, z[k]])
        payload.set_data([y[k]], [z[k]])
        start = max(0, k - trail_samples)
        trail.set_data(y[start:k + 1], z[start:k + 1])
        e = q[k] - q_d[k]
        label.set_text(f't = {t[k] - t[0]:.2f} s\ne_phi = {e[0]:+.2e} rad\n'
                       f'e_ell = {e[1]:+.2e} m')
        return ghost, ghost_tip, arm, payload, trail, label

    animation = FuncAnimation(fig, draw, frames=[int(k) for k in frames], blit=False)
    animation.save(str(path), writer=PillowWriter(fps=FRAME_RATE), dpi=80)
    return path
