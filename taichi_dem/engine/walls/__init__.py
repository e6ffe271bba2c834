"""The walls as Taichi fields, and the host-side control of moving and servo walls."""
