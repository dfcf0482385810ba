"""Neural learning after damage, after Manoonpong, Kolodziejski, Wörgötter and Morimoto
(Advances in Complex Systems, 2013; the paper's reference 11): correlation-based learning
(ICO, input correlation learning) combined with reward-based learning.

The learner owns the plastic synapses of :data:`neuro.weights.LEARNED_SYNAPSES` (a detector
neuron onto a motor neuron). Each has two weights, added as in reference 11, where the outputs
of the correlation-based and the reward-based learner are summed:

* **ICO** (:func:`ico_update`): ``dw/dt = mu * u_p * d(u_r)/dt``, with the predictive input
  ``u_p`` the detector neuron and the reflex ``u_r`` the output of a fixed reflex: a heading
  reflex that steers the rear wheel against the yaw rate the gyro senses while the network
  commands straight wheeling, ``u_r = -REFLEX_GAIN * sign(y) * max(0, |y| - REFLEX_THRESHOLD)``
  (``y`` the low-passed yaw rate, rad/s). Only a growing reflex teaches (the derivative of
  ``|u_r|`` is rectified, the sign is the reflex's): a reflex that fades because the learned
  synapse took over does not unlearn it (**R**, a choice of this lab). Learning stops once the
  learned synapse keeps the yaw rate below the threshold, where the reflex is silent.
* **reward-modulated** (:func:`reward_update`): node perturbation. Exploration noise ``xi`` is
  added to each synapse's contribution, an eligibility trace ``e(t+1) = lam * e(t) + xi * u_p``
  remembers it, and ``dw = eta * (R - Rbar) * e`` with the reward ``R = -|y|`` and ``Rbar`` its
  running mean. It tunes the weight below the reflex threshold, where ICO no longer learns.

Learning acts only while the network commands straight wheeling (the front wheels' neurons
equal and the rear wheel's near 0): then the body's yaw rate should be zero, and any turn is
the damage's. The noise comes from the simulation's seed and the period's index, so a run with
learning is reproducible and a restored one continues exactly.
"""

from __future__ import annotations

import math

import numpy as np

from neuro.weights import LEARNED_SYNAPSES

SYNAPSES = tuple((s, t) for s, t, _ in LEARNED_SYNAPSES)
N = len(SYNAPSES)
MU = 0.5  # R: ICO learning rate (per unit of reflex change)
ETA = 20.0  # R: reward-based learning rate
EXPLORE = 0.05  # R: exploration noise (motor units)
ELIGIBILITY = 0.9  # R: decay of the eligibility trace per period
BASELINE = 0.95  # R: decay of the reward's running mean per period
YAW_FILTER = 0.8  # R: low-pass of the gyro's yaw rate per period
REFLEX_GAIN = 10.0  # R: rear wheel command per rad/s of yaw rate above the threshold
REFLEX_THRESHOLD = 0.01  # R: rad/s (a healthy robot's straight wheeling stays below)
STRAIGHT_TOLERANCE = 0.05  # R: front wheel neurons within this count as straight
WEIGHT_LIMIT = 1.5
_ZEROS = [0.0] * N
_ZEROS3 = [0.0] * (3 * N)
STATE_SIZE = 2 * N + N + 4  # w_ico, w_rl, eligibility, yaw filter, reflex, |reflex|, baseline


def ico_update(w: float, u_p: float, reflex: float, reflex_previous: float, mu: float) -> float:
    """One ICO step: ``w + mu * u_p * sign(reflex) * max(0, |reflex| - |reflex_previous|)``
    (the time step is one period, so ``d(u_r)/dt * dt`` is the change of the reflex)."""
    grow = max(0.0, abs(reflex) - abs(reflex_previous))
    sign = 1.0 if reflex > 0.0 else -1.0 if reflex < 0.0 else 0.0
    return w + mu * u_p * sign * grow


def reward_update(
    w: float, eligibility: float, reward: float, baseline: float, eta: float
) -> float:
    """One reward-modulated step: ``w + eta * (reward - baseline) * eligibility``."""
    return w + eta * (reward - baseline) * eligibility


class Learner:
    """The plastic synapses and their learning rules for one robot.

    Args:
        seed: seeds the exploration noise (with the period's index).
        rate: scales both learning rates (1 = :data:`MU`, :data:`ETA`).
    """

    def __init__(self, seed: int = 0, rate: float = 1.0) -> None:
        self.seed = int(seed)
        self.on = False
        self.rate = check_rate(rate)
        self.reset()

    def reset(self) -> None:
        """Forget what was learned (every learned weight back to 0)."""
        self.filters = np.zeros(2)
        self.w_ico = np.zeros(N)
        self.w_rl = np.zeros(N)
        self.eligibility = np.zeros(N)
        self.reward_baseline = 0.0
        self._noise = np.zeros(N)
        self._eligible = False  # any eligibility trace not 0
        self._learned = False  # any learned weight not 0 (checked on every period)
        self._values = _ZEROS

    @property
    def yaw(self) -> float:
        """The low-passed yaw rate (rad/s), kept in :attr:`filters` with :attr:`reflex` (an
        array the compiled control period of ``robot.period`` updates in place)."""
        return float(self.filters[0])

    @yaw.setter
    def yaw(self, value: float) -> None:
        self.filters[0] = value

    @property
    def reflex(self) -> float:
        """The heading reflex's last output (motor units)."""
        return float(self.filters[1])

    @reflex.setter
    def reflex(self, value: float) -> None:
        self.filters[1] = value

    @property
    def weights(self) -> dict[str, float]:
        """Each learned synapse's weight, ``"D4 -> M2"``: the ICO and reward parts summed."""
        w = self.w_ico + self.w_rl
        return {f"{s} -> {t}": float(v) for (s, t), v in zip(SYNAPSES, w.tolist(), strict=True)}

    def contribution(self, detect: dict[str, float], index: int) -> dict[str, float]:
        """What the learned synapses add to each motor neuron this period (with exploration
        noise while learning), given the detector outputs by neuron name."""
        if self.on:
            rng = np.random.default_rng((self.seed, 0x1EA, index))
            self._noise = rng.normal(0.0, EXPLORE, N)
        else:
            self._noise = np.zeros(N)
        out: dict[str, float] = {}
        w = self.w_ico + self.w_rl
        for k, (source, target) in enumerate(SYNAPSES):
            u = detect.get(source, 0.0)
            out[target] = out.get(target, 0.0) + (w[k] + self._noise[k]) * u
        return out

    def reflex_output(self) -> float:
        """The heading reflex onto the rear wheel M2 (motor units), from the filtered yaw."""
        y = self.yaw
        excess = max(0.0, abs(y) - REFLEX_THRESHOLD)
        return -REFLEX_GAIN * math.copysign(excess, y) if excess > 0.0 else 0.0

    @property
    def learned(self) -> bool:
        """Whether any learned weight is not 0."""
        return self._learned

    @property
    def values(self) -> list[float]:
        """Each learned synapse's weight (ICO and reward parts summed), in :data:`SYNAPSES`
        order (do not modify)."""
        return self._values

    def set_weights(self, ico: np.ndarray, reward: np.ndarray) -> None:
        """Put learned weights in place (``ico`` and ``reward``: one per synapse)."""
        self.w_ico = np.array(ico, dtype=float)
        self.w_rl = np.array(reward, dtype=float)
        self._weights_changed()

    def _weights_changed(self) -> None:
        self._learned = bool(self.w_ico.any() or self.w_rl.any())
        self._values = (self.w_ico + self.w_rl).tolist() if self._learned else _ZEROS

    def idle(self, yaw_rate: float, straight: bool) -> None:
        """:meth:`learn` while learning is off with nothing learned, in plain floats: the yaw
        filter and the reflex run on, the eligibility traces decay (nothing else changes)."""
        self.yaw = YAW_FILTER * self.yaw + (1.0 - YAW_FILTER) * float(yaw_rate)
        self.reflex = self.reflex_output() if straight else 0.0
        if self._eligible:
            self.eligibility *= ELIGIBILITY
            self._eligible = bool(self.eligibility.any())

    def learn(self, detect: dict[str, float], yaw_rate: float, straight: bool) -> None:
        """One period of both rules, after the physics step: ``yaw_rate`` the gyro's (rad/s),
        ``straight`` whether the network commanded straight wheeling this period."""
        self.yaw = YAW_FILTER * self.yaw + (1.0 - YAW_FILTER) * float(yaw_rate)
        previous = self.reflex
        self.reflex = self.reflex_output() if straight else 0.0
        if not (self.on and straight):
            self.eligibility *= ELIGIBILITY
            return
        reward = -abs(self.yaw)
        self._eligible = True
        for k, (source, _) in enumerate(SYNAPSES):
            u = detect.get(source, 0.0)
            self.w_ico[k] = ico_update(self.w_ico[k], u, self.reflex, previous, MU * self.rate)
            self.eligibility[k] = ELIGIBILITY * self.eligibility[k] + self._noise[k] * u
            self.w_rl[k] = reward_update(
                self.w_rl[k], self.eligibility[k], reward, self.reward_baseline, ETA * self.rate
            )
        np.clip(self.w_ico, -WEIGHT_LIMIT, WEIGHT_LIMIT, out=self.w_ico)
        np.clip(self.w_rl, -WEIGHT_LIMIT, WEIGHT_LIMIT, out=self.w_rl)
        self._weights_changed()
        self.reward_baseline = BASELINE * self.reward_baseline + (1.0 - BASELINE) * reward

    # ---------------------------------------------------------------- state
    def get_state(self) -> np.ndarray:
        """:data:`STATE_SIZE` floats (:meth:`set_state` restores them)."""
        return np.array(self.state_list())

    def state_list(self) -> list[float]:
        """:meth:`get_state` as a list (one assignment fills a trace row's state)."""
        scalars = [self.yaw, self.reflex, float(self.on), self.reward_baseline]
        if not (self._learned or self._eligible):
            return [*_ZEROS3, *scalars]
        return [*self.w_ico.tolist(), *self.w_rl.tolist(), *self.eligibility.tolist(), *scalars]

    def set_state(self, state: np.ndarray) -> None:
        s = np.asarray(state, dtype=float)
        self.w_ico = s[:N].copy()
        self.w_rl = s[N : 2 * N].copy()
        self.eligibility = s[2 * N : 3 * N].copy()
        self.yaw, self.reflex = float(s[3 * N]), float(s[3 * N + 1])
        self.on = bool(s[3 * N + 2])
        self.reward_baseline = float(s[3 * N + 3])
        self._eligible = bool(self.eligibility.any())
        self._weights_changed()

    def dumps(self) -> str:
        """The learned synapses as TOML (source, target, weight, tag ``learned``)."""
        lines = [
            "# Synapses learned after damage by trisphere-lab (ICO + reward-modulated learning).",
            "# Each adds weight * detector neuron to the motor neuron's output.",
            "format = 1",
            f"rate = {self.rate!r}",
            "synapses = [",
        ]
        for (s, t), wi, wr in zip(SYNAPSES, self.w_ico.tolist(), self.w_rl.tolist(), strict=True):
            lines.append(
                f'  {{ source = "{s}", target = "{t}", weight = {wi + wr!r}, '
                f'ico = {wi!r}, reward = {wr!r}, tag = "learned" }},'
            )
        lines.append("]")
        return "\n".join(lines) + "\n"


def check_rate(rate: float) -> float:
    """A learning rate factor: a finite number >= 0, else ValueError in one line."""
    try:
        r = float(rate)
    except (TypeError, ValueError):
        raise ValueError(f"learning rate must be a number >= 0, not {rate!r:.40}") from None
    if not (math.isfinite(r) and r >= 0.0):
        raise ValueError(f"learning rate must be a finite number >= 0, not {r}")
    return r
