"""The interactive simulator: a window-free :class:`Controller` (every control, testable
headless), what it draws (``view.py``) and its status line (``status.py``), and the window
front ends that map events onto it (``window.py``).
``apps/interactive.py`` is the command line."""

from .controller import Controller
from .status import Status
from .view import COLOUR_MODES, contact_pressure

__all__ = ["COLOUR_MODES", "Controller", "Status", "contact_pressure"]
