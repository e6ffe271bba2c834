"""Error flags set inside kernels and turned into readable errors by the driver."""

from __future__ import annotations

import taichi as ti

OK = 0
OUT_OF_DOMAIN = 1
CONTACT_SLOTS = 2

MESSAGES = {
    OUT_OF_DOMAIN: "disk {who} left the gridded domain (or its position is not a number)",
    CONTACT_SLOTS: "disk {who} has more neighbours within the skin than numerics.contact_slots",
}


@ti.data_oriented
class Flags:
    """``code`` (the largest error code raised) and ``who`` (a disk that raised it)."""

    def __init__(self):
        self.code = ti.field(ti.i32, shape=())
        self.who = ti.field(ti.i32, shape=())

    @ti.func
    def set(self, code, who):
        # Plain stores, not atomic_max: any one raiser is enough, and an atomic on a 0-d field
        # made the whole table-build kernel a no-op on the Vulkan backend (lavapipe).
        self.code[None] = code
        self.who[None] = who

    def read(self) -> tuple[int, int]:
        return int(self.code[None]), int(self.who[None])

    def clear(self) -> None:
        self.code[None] = OK
        self.who[None] = -1
