"""Simulated ATI Gamma F/T reading: the physical wrench plus fitted noise, bias, quantisation.

Pure core :func:`ft_sample`; LeafSystem :class:`SimulatedFtSensor` samples it at ``rate`` into
discrete state (zero-order hold). Sample ``k`` (taken at t = k / rate) draws its noise from
``numpy.random.default_rng([seed, k])``; the optional per-run bias from
``default_rng([seed, 0xB1A5])``. A sensor told its reader's period (``read_period``, a whole
number m ≥ 2 of samples) takes only the samples the reader sees, the last one before each read
(period m T, offset (m − 1) T): the same values as at the full rate, for less work. With
``compute_on_read`` it instead computes a reading only when it is read: at t, sample
``ceil(t·rate) − 1`` from the wrench at t. Where the wrench changes only at the reader's
instants (the plant's reaction output, sampled at its step, with the step a whole number of
read periods), that too is the full-rate sensor's value, and the simulator has no stop between
reads.

Ports:
    input:  ``wrench_true`` (6: [fx, fy, fz, tx, ty, tz] [N, N·m], sensor frame).
    output: ``wrench_measured`` (6, same layout, multiples of 1/counts_per_force and
            1/counts_per_torque).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_fold.config.sensors import FtSensorConfig

BIAS_STREAM = 0xB1A5


def counts_per_unit(config: FtSensorConfig) -> np.ndarray:
    """(6,) counts per N (forces) and per N·m (torques)."""
    return np.array([config.counts_per_force] * 3 + [config.counts_per_torque] * 3)


def noise_std(config: FtSensorConfig) -> np.ndarray:
    """(6,) Gaussian noise std [N, N·m]."""
    return np.array(list(config.force_noise_std) + list(config.torque_noise_std), float)


def run_bias(config: FtSensorConfig, seed: int) -> np.ndarray:
    """(6,) total bias of a run: the configured bias plus the seeded random part [N, N·m]."""
    rng = np.random.default_rng([int(seed), BIAS_STREAM])
    return (np.asarray(config.bias, float)
            + rng.standard_normal(6) * np.asarray(config.bias_random_std, float))


def quantise(wrench: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Round to whole counts, as the ATI controller reports them."""
    return np.round(np.asarray(wrench, float) * counts) / counts


def ft_sample(wrench_true: np.ndarray, bias: np.ndarray, std: np.ndarray, counts: np.ndarray,
              rng: np.random.Generator) -> np.ndarray:
    """One reading: ``quantise(true + bias + N(0, std²))``.

    Raises:
        ValueError: ``wrench_true`` is not 6 finite numbers.
    """
    w = np.asarray(wrench_true, float).reshape(-1)
    if w.shape != (6,) or not np.all(np.isfinite(w)):
        raise ValueError(f"wrench_true must be 6 finite numbers, got {w}")
    return quantise(w + bias + rng.standard_normal(6) * std, counts)


def samples_read(sample_period: float, read_period: float | None) -> tuple[float, float]:
    """(period, offset) [s] of the samples a reader every ``read_period`` sees: every sample
    (``sample_period``, 0) unless ``read_period`` is a whole number m ≥ 2 of samples, then
    (m T, (m − 1) T)."""
    if read_period is None:
        return sample_period, 0.0
    m = round(read_period / sample_period)
    if m < 2 or abs(m * sample_period - read_period) > 1e-9 * read_period:
        return sample_period, 0.0
    return m * sample_period, (m - 1) * sample_period


class SimulatedFtSensor(LeafSystem):
    """The ATI reading at ``config.rate`` (zero-order hold between samples).

    A non-finite true wrench (a diverged physics step) holds the previous reading instead of
    stopping the control loop; ``num_rejected`` counts such samples (state element 7).

    Args:
        config: noise, bias, quantisation and rate.
        seed: random seed.
        read_period: period [s] of the only reader (e.g. the controller's tick), or None to
            sample at the full rate. When it is a whole number m ≥ 2 of sample periods T, the
            sensor samples every m T at offset (m − 1) T: each read at t = j m T sees sample
            j m − 1, as it would at the full rate.
        compute_on_read: with such a ``read_period``, compute each reading when it is read
            (direct feedthrough, see the module docstring); the state, updated at every read
            instant j m T, keeps the last finite reading and the counts. Exact only when the
            wrench changes at read instants alone.
    """

    def __init__(self, config: FtSensorConfig, seed: int,
                 read_period: float | None = None, compute_on_read: bool = False) -> None:
        super().__init__()
        self._seed = int(seed)
        self._rate = float(config.rate)
        self._counts = counts_per_unit(config)
        self._std = noise_std(config)
        self._bias = run_bias(config, seed)
        self._input = self.DeclareVectorInputPort("wrench_true", 6)
        # state: [reading(6), samples taken, rejected count]
        x0 = np.concatenate([quantise(self._bias, self._counts), [0.0, 0.0]])
        self._state = self.DeclareDiscreteState(x0)
        period, offset = samples_read(1.0 / self._rate, read_period)
        if offset > 0.0 and compute_on_read:  # compute each reading when it is read
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._note_read)
            self._output = self.DeclareVectorOutputPort("wrench_measured", 6,
                                                        self._calc_when_read)
        else:
            self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._sample)
            self._output = self.DeclareVectorOutputPort(
                "wrench_measured", 6, self._calc, prerequisites_of_calc={self.xd_ticket()})

    def num_rejected(self, context) -> int:
        """Samples whose true wrench was not finite (the reading was held)."""
        return int(context.get_discrete_state(self._state).get_value()[7])

    def _reading(self, context, k: int, held: np.ndarray) -> tuple[np.ndarray, bool]:
        """Sample ``k`` of the wrench at the context's time, or ``held`` if it is not finite."""
        rng = np.random.default_rng([self._seed, k])
        try:
            return ft_sample(self._input.Eval(context), self._bias, self._std, self._counts,
                             rng), True
        except ValueError:
            return held, False

    def _sample(self, context, discrete_state) -> None:
        x = context.get_discrete_state(self._state).get_value().copy()
        k = int(round(context.get_time() * self._rate))
        x[:6], ok = self._reading(context, k, x[:6])
        x[6] += 1.0
        x[7] += 0.0 if ok else 1.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)

    def _calc(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:6])

    def _calc_when_read(self, context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._state).get_value()
        k = math.ceil(context.get_time() * self._rate - 1e-6) - 1
        output.SetFromVector(x[:6] if k < 0 else self._reading(context, k, x[:6])[0])

    def _note_read(self, context, discrete_state) -> None:
        x = context.get_discrete_state(self._state).get_value().copy()
        x[:6] = self._output.Eval(context)  # the reading the reader gets now (cached)
        x[6] += 1.0
        x[7] += 0.0 if np.all(np.isfinite(self._input.Eval(context))) else 1.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)
