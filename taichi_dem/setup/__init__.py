"""The initial scene, before any kernel: seeded or read disks, masses, stable time steps."""
