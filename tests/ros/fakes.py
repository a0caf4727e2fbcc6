"""Policies with known misbehaviour, loaded by ``litevla-infer`` as ``tests.ros.fakes:<name>``."""

import os
import time

from litevla.policy import prediction_from_text


class Scripted:
    """Answers ``text`` for ``healthy`` queries, then does ``then`` (raise or stall)."""

    def __init__(self, text: str, healthy: int = 10**9, then: str = "") -> None:
        self.text, self.healthy, self.then, self.calls = text, healthy, then, 0

    def predict(self, image, instruction):
        self.calls += 1
        if self.calls > self.healthy:
            mark = os.environ.get("LITEVLA_TEST_FAULT_FILE")
            if mark and not os.path.exists(mark):  # the first failure's instant
                with open(mark, "w") as file:
                    file.write(repr(time.time()))
            if self.then == "raise":
                raise RuntimeError("the policy broke")
            time.sleep(3600)  # stall
        time.sleep(0.05)
        return prediction_from_text(self.text, {"total": 0.05})


def garbage(config):
    return Scripted("forward_0.2_3.0s now!")


def forward(config):
    return Scripted("forward_0.1_1.0s")


def forward_then_raise(config):
    return Scripted("forward_0.1_5.0s", healthy=10, then="raise")


def forward_then_stall(config):
    return Scripted("forward_0.1_5.0s", healthy=10, then="stall")
