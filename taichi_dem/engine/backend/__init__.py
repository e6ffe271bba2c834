"""Taichi's set-up and plumbing: ti.init, the Vulkan layout, the frontend cache, the
field registry and bulk transfers."""
