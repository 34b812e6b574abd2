"""n-step transitions: ``(s_t, a_t, R_t, s_{t+m}, d, m)`` with ``R_t = sum_{k<m} gamma^k r_{t+k}``.

The paper's TD3 uses one-step targets ``y = r + gamma (1 - d) Q'(s', a')``. With ``n > 1`` the
target becomes ``y = R_t + gamma^m (1 - d) Q'(s_{t+m}, a')`` (Sutton & Barto 7.1; DDPGfD uses it
for its demonstrations), so a goal reward reaches states ``n`` steps back in one update. ``m = n``
inside an episode; an episode that ends (goal, collision or truncation) before ``n`` steps gives
``m < n`` and its last next state; ``d`` is 1 only when the episode ended terminally within the
``m`` steps, so a truncation still bootstraps. ``n = 1`` reproduces the one-step transitions.

:class:`NStepAccumulator` builds them online from the batched env, vectorized over environments;
:func:`nstep_episodes` builds them offline from whole episodes (the expert buffer E).
"""

from __future__ import annotations

import numpy as np

from expertnav.core.constants import ACT_DIM, OBS_DIM


class NStepAccumulator:
    """Per-env queues of the last ``n`` steps; :meth:`push` returns the transitions that completed.

    Each queue entry keeps its state, action, discounted return so far and step count; every push
    adds ``gamma^m r`` to the live entries. An entry leaves when it has ``n`` steps, or, with all
    the entries of its env, when the env's episode ends.
    """

    _STATE = ("obs", "act", "ret", "m", "len")  #: the arrays that :meth:`state_dict` saves

    def __init__(self, num_envs: int, n: int, gamma: float, obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM):
        if n < 1:
            raise ValueError(f"n-step horizon must be >= 1, got {n}")
        self.num_envs, self.n, self.gamma = int(num_envs), int(n), float(gamma)
        e = self.num_envs
        self.obs = np.zeros((e, n, obs_dim), np.float32)  # oldest entry first
        self.act = np.zeros((e, n, act_dim), np.float32)
        self.ret = np.zeros((e, n), np.float64)
        self.m = np.zeros((e, n), np.int64)  # steps accumulated per entry
        self.len = np.zeros(e, np.int64)  # live entries per env

    def push(self, obs, act, rew, next_obs, term, trunc) -> dict[str, np.ndarray]:
        """One batched env step: obs (E, 24), act (E, 2), rew (E,), next_obs (E, 24) (the real next
        state, also at an episode's end), term / trunc (E,) bool. Returns the completed n-step
        transitions as a dict of buffer fields (K rows, K >= 0), ordered by env then age."""
        e = np.arange(self.num_envs)
        pos = self.len
        self.obs[e, pos], self.act[e, pos] = obs, act
        self.ret[e, pos], self.m[e, pos] = 0.0, 0
        self.len = pos + 1
        live = np.arange(self.n)[None, :] < self.len[:, None]  # (E, n)
        self.ret += np.where(live, self.gamma ** self.m * np.asarray(rew, np.float64)[:, None], 0.0)
        self.m += live
        ended = np.asarray(term, bool) | np.asarray(trunc, bool)
        full = (self.len == self.n) & ~ended
        # all entries of ended envs leave; the oldest entry of full envs leaves
        out = live & ended[:, None]
        out[:, 0] |= full
        ei, qi = np.nonzero(out)
        res = {"obs": self.obs[ei, qi].copy(), "act": self.act[ei, qi].copy(),
               "rew": self.ret[ei, qi].astype(np.float32), "next_obs": np.asarray(next_obs, np.float32)[ei],
               "done": np.asarray(term, np.float32)[ei], "horizon": self.m[ei, qi].astype(np.float32)}
        if full.any():  # shift the queues of full envs by one
            for a in (self.obs, self.act, self.ret, self.m):
                a[full] = np.roll(a[full], -1, axis=1)
            self.len[full] -= 1
        self.len[ended] = 0
        return res

    def state_dict(self) -> dict:
        return {k: getattr(self, k).copy() for k in self._STATE}

    def load_state_dict(self, state: dict) -> None:
        for k in self._STATE:
            getattr(self, k)[...] = state[k]


def nstep_episodes(t: dict[str, np.ndarray], episode_ends: np.ndarray, n: int, gamma: float) -> dict[str, np.ndarray]:
    """n-step transitions of whole episodes stored back to back.

    ``t``: one-step fields obs, act, rew, next_obs, done (M rows); ``episode_ends``: (M,) bool, True
    on each episode's last transition. Row i keeps (obs_i, act_i) and gets
    ``R_i = sum_{k<m} gamma^k r_{i+k}``, next_obs and done of row ``i + m - 1``, horizon m, where
    ``m = min(n, rows left in its episode)``.
    """
    if n < 1:
        raise ValueError(f"n-step horizon must be >= 1, got {n}")
    ends = np.asarray(episode_ends, bool)
    m_rows = len(ends)
    # last row of each row's episode
    last = np.flatnonzero(ends)
    if m_rows and (not len(last) or last[-1] != m_rows - 1):
        raise ValueError("episode_ends must mark the last row")
    ep_last = last[np.searchsorted(last, np.arange(m_rows))]
    idx = np.arange(m_rows)
    horizon = np.minimum(n, ep_last - idx + 1)
    rew = np.asarray(t["rew"], np.float64)
    ret = np.zeros(m_rows)
    for k in range(n):  # n passes over all rows, no loop per sample
        j = np.minimum(idx + k, m_rows - 1)
        ret += np.where(k < horizon, gamma ** k * rew[j], 0.0)
    tail = idx + horizon - 1
    return {"obs": t["obs"], "act": t["act"], "rew": ret.astype(np.float32), "next_obs": t["next_obs"][tail],
            "done": t["done"][tail], "horizon": horizon.astype(np.float32)}
