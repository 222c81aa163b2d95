"""Polling for tests that watch a running episode or a browser."""

import time


def wait_until(condition, timeout_s: float, what: str, *, poll_s: float = 0.3):
    """The first truthy value of `condition()`, polled every `poll_s` s; AssertionError after `timeout_s` s."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
