"""Reading recorded pedestrian trajectories in the ETH/UCY ``obsmat`` format.

Each row: ``frame pedestrian_id pos_x pos_z pos_y v_x v_z v_y`` (metres, metres per
second, ground plane; the z columns are unused). navkit reads such files; it ships none.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from navkit.errors import ConfigError


@dataclass(frozen=True, eq=False)
class Recording:
    """Pedestrian tracks of one recording.

    ids: (P,) pedestrian ids, sorted. tracks: per pedestrian, times (n,) [s] and
    positions (n, 2) [m] of its annotations, in time order.
    """

    ids: NDArray[np.int64]
    tracks: tuple[tuple[NDArray[np.float64], NDArray[np.float64]], ...]

    def positions_at(self, times_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """(P, T, 2) positions at ``times_s`` (T,), linearly interpolated between
        annotations, NaN before a pedestrian's first and after its last annotation."""
        times = np.asarray(times_s, dtype=float)
        out = np.full((len(self.ids), len(times), 2), np.nan)
        for p, (t, xy) in enumerate(self.tracks):  # per pedestrian, once per trial
            # A nanosecond of slack: sample instants k * period carry rounding error.
            inside = (times >= t[0] - 1e-9) & (times <= t[-1] + 1e-9)
            out[p, inside, 0] = np.interp(times[inside], t, xy[:, 0])
            out[p, inside, 1] = np.interp(times[inside], t, xy[:, 1])
        return out


def read_obsmat(path: str | Path, *, frame_rate_hz: float, pedestrians: Iterable[int] | None = None) -> Recording:
    """Read an ``obsmat`` file; time = frame / ``frame_rate_hz``. ``pedestrians`` keeps only those ids."""
    path = Path(path)
    try:
        data = np.loadtxt(path, ndmin=2)
    except FileNotFoundError:
        raise ConfigError(str(path), "", "no such recording file") from None
    except ValueError as exc:
        raise ConfigError(str(path), "", f"not an obsmat file (8 numeric columns per row): {exc}") from None
    if data.shape[1] != 8 or data.shape[0] == 0:
        raise ConfigError(str(path), "", f"expected rows of 8 numbers (frame id x z y vx vz vy), found shape {data.shape}")
    frame, ped, x, y = data[:, 0], data[:, 1].astype(np.int64), data[:, 2], data[:, 4]
    wanted = None if pedestrians is None else set(int(i) for i in pedestrians)
    ids = np.unique(ped) if wanted is None else np.array(sorted(wanted), dtype=np.int64)
    tracks = []
    for i in ids:
        rows = np.flatnonzero(ped == i)
        if rows.size == 0:
            raise ConfigError(str(path), "", f"pedestrian {i} is not in the recording")
        order = rows[np.argsort(frame[rows], kind="stable")]
        tracks.append((frame[order] / frame_rate_hz, np.column_stack([x[order], y[order]])))
    return Recording(ids, tuple(tracks))
