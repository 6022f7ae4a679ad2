"""Stopping a run and resuming it with exactly the same numbers.

A training loop polls ``stop()`` once per env step; when it says yes, the loop ends after
that step and hands back a *snapshot*: arrays (a Q-table or network weights, Adam's
moments, the replay buffer) and a JSON-able dict (counters, every random generator's
state). Nothing is pickled.

The env is the one piece whose state we cannot read in general. We restore it by
**replay**: remember the env's random-generator state just before the current episode's
``reset`` and the actions taken since; to resume, put that generator state back, ``reset``
(which draws the same start) and re-play the actions. That reproduces the env exactly for
any env whose randomness comes from its ``np_random``, as gymnasium's do.
"""

import signal

import numpy as np


class TrainingDiverged(ValueError):
    """A loss or Q-value became NaN or infinite; ``result`` holds what was learned so far."""

    def __init__(self, message, result=None):
        super().__init__(message)
        self.result = result


class EpisodeTape:
    """Records what is needed to rebuild the env mid-episode: the env generator's state
    before this episode's reset, whether that reset was the seeded first one, the actions."""

    def __init__(self):
        self.rng_state, self.first, self.seed, self.actions = None, True, None, []

    def reset(self, env, seed=None):
        """``env.reset``, remembering how to redo it."""
        self.first, self.seed = seed is not None, seed
        self.rng_state = None if self.first else env.unwrapped.np_random.bit_generator.state
        self.actions = []
        return env.reset(seed=seed)

    def record(self, action):
        self.actions.append(int(action))

    def state(self):
        return {"rng_state": self.rng_state, "first": self.first, "seed": self.seed}, \
            np.array(self.actions, dtype=np.int64)

    @staticmethod
    def replay(env, meta, actions):
        """Bring a fresh ``env`` to where the recorded episode was; returns the tape, the
        current observation and the episode's return and length so far."""
        tape = EpisodeTape()
        if meta["first"]:
            obs, _ = tape.reset(env, seed=meta["seed"])
        else:
            env.reset(seed=0)                                  # creates np_random
            env.unwrapped.np_random.bit_generator.state = meta["rng_state"]
            obs, _ = tape.reset(env)
        ret = 0.0
        for action in actions:
            obs, reward, *_ = env.step(int(action))
            tape.record(action)
            ret += reward
        return tape, obs, ret, len(actions)


class StopOnInterrupt:
    """``stop()`` for a training loop: True once Ctrl-C was pressed. A second Ctrl-C
    interrupts at once, as usual."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def __enter__(self):
        def handler(signum, frame):
            if self.requested:
                raise KeyboardInterrupt
            self.requested = True
            print("\ninterrupt: stopping after this step (Ctrl-C again to abort)", flush=True)
        self._previous = signal.signal(signal.SIGINT, handler)
        return self

    def __exit__(self, *exc):
        signal.signal(signal.SIGINT, self._previous)
        return False

    def __call__(self):
        return self.requested
