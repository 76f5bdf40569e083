"""A test sampler that holds chosen jobs until the test lets them go (fault tests).

``Gated`` gives ``random``'s values, but constructing it for a seed >= ``GATE_SEED``
waits until the file named by the environment variable ``SB_TEST_GATE`` exists.  A test
that runs ``samplerbench run`` with it (``PYTHONPATH`` including this folder, the config
naming ``"gated_sampler:Gated"``) decides which jobs finish and which are still running
when it interrupts, kills a worker or a scheduler, so the run can neither finish before
the fault (on a fast machine) nor need minutes of real work to be interrupted.
"""

import os
import time

from samplers.independent import RandomSampler

GATE_SEED = 2


class Gated(RandomSampler):
    """``random``'s values; construction for seed >= GATE_SEED waits for $SB_TEST_GATE."""

    nested = False  # one job per spp level, as a per-level sampler runs

    def __init__(self, seed=0, spp=None, **params):
        super().__init__(seed=seed, spp=spp, **params)
        while seed >= GATE_SEED and not os.path.exists(os.environ["SB_TEST_GATE"]):
            time.sleep(0.05)
