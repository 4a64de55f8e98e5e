"""Small helpers the test modules share (imported as ``helpers``: pytest puts tests/ on sys.path)."""

import os
import signal


class SignalAt:
    """A frame writer that sends ``sig`` to this process when frame ``n`` is written (SIGTERM: the
    run stops there with a checkpoint)."""

    def __init__(self, n: int, sig=signal.SIGTERM):
        self.n, self.sig = n, sig

    def open(self, info):
        pass

    def write(self, frame):
        if frame.index == self.n:
            os.kill(os.getpid(), self.sig)

    def close(self):
        pass


def assert_state_round_trip(cosim, t: float, h: float) -> None:
    """A co-simulation object (``serialize_state``, ``do_step``, ``get_outputs``,
    ``deserialize_state``) restored from its serialized state steps on to the same outputs: the
    state taken at ``t`` [s], a step of ``h`` [s], the state restored, the same step again."""
    data = cosim.serialize_state()
    cosim.do_step(t, h)
    first = cosim.get_outputs()
    cosim.deserialize_state(data)
    cosim.do_step(t, h)
    assert cosim.get_outputs() == first
