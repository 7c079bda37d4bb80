"""deferred_signals: Ctrl-C and SIGTERM wait for a write in place to finish."""

from __future__ import annotations

import os
import signal

import pytest

from calib.atomic import deferred_signals


def test_ctrl_c_waits_until_the_block_ends():
    done = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGINT)
            done.append("after the signal")  # the block goes on
        done.append("never")  # delivered as the block ends
    assert done == ["after the signal"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_nothing_is_delivered_without_a_signal():
    with deferred_signals():
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
