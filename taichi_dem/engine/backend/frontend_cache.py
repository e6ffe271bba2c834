"""Taichi's kernel frontend without its repeated source formatting: a cache of the same strings.

Why: Taichi 1.7 runs a kernel's Python AST through its transformer every time the kernel is
materialised (every new runtime, every new field set), even when its offline cache then
supplies the compiled code. For every statement and expression the transformer formats an
excerpt of the source (file, line, the line and a caret line, each wrapped by ``textwrap``)
for error messages and debug info, and before that it reads the function's source again
(``inspect.getsourcelines``, which tokenizes the file from the function on). The engine's
kernels inline the same ``ti.func``s many times, so the same excerpt is formatted over and
over: in a 30-disk run from a warm kernel cache, 28,000 excerpts took 1.8 s and reading the
sources 0.4 s of the 5.6 s spent building the simulation and running it.

:func:`install` wraps the method that formats the excerpts
(``ASTTransformerContext.get_pos_info``) in a dictionary keyed by everything an excerpt is
made from: the file, the function, the node's kind and positions, and the source lines it
shows. It keeps each function's source lines by its code object (closures made from one
``def`` share it, and holding it keeps no closure alive), and the lines the frontend wraps
and dedents from them (:class:`CachedTextwrap`). So both return the very values
Taichi's own functions would, and the compiled kernels, their cache keys and every error
message stay as they were. Installed by :func:`taichi_dem.engine.backend.runtime.init`; Taichi
versions other than 1.7 are left alone (the project pins ``taichi>=1.7,<1.8``).
"""

import ast
import textwrap

import taichi as ti

_BLOCKS = (ast.For, ast.While, ast.FunctionDef, ast.If)  # excerpts that stop at the body
_installed = False


def install() -> bool:
    """Cache Taichi's source excerpts (idempotent). False where this Taichi has no such
    method to wrap (another version): then nothing changes."""
    global _installed
    if _installed:
        return True
    if tuple(ti.__version__[:2]) != (1, 7):
        return False
    try:
        from taichi.lang import kernel_impl
        from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext
    except ImportError:
        return False
    original = getattr(ASTTransformerContext, "get_pos_info", None)
    read_lines = getattr(kernel_impl, "getsourcelines", None)
    if original is None or read_lines is None:
        return False
    excerpts = {}

    def get_pos_info(self, node):
        lines = tuple(self.src[node.lineno - 1:node.end_lineno])
        body_line = node.body[0].lineno if isinstance(node, _BLOCKS) and node.body else 0
        key = (self.file, self.func.func.__name__, self.lineno_offset, self.indent,
               isinstance(node, _BLOCKS), body_line, node.lineno, node.col_offset,
               node.end_lineno, node.end_col_offset, lines)
        text = excerpts.get(key)
        if text is None:
            text = excerpts[key] = original(self, node)
        return text

    sources = {}

    def getsourcelines(func):
        code = getattr(func, "__code__", None)
        if code is None:
            return read_lines(func)
        if code not in sources:
            lines, start = read_lines(func)
            sources[code] = (tuple(lines), start)
        lines, start = sources[code]
        return list(lines), start  # a fresh list: the caller may change it

    get_pos_info.__wrapped__ = original
    getsourcelines.__wrapped__ = read_lines
    ASTTransformerContext.get_pos_info = get_pos_info
    kernel_impl.getsourcelines = getsourcelines
    if getattr(kernel_impl, "textwrap", None) is textwrap:
        kernel_impl.textwrap = CachedTextwrap()
    _installed = True
    return True


class CachedTextwrap:
    """The ``textwrap`` that Taichi's frontend calls (``fill`` on each source line of a
    function, ``dedent`` on the function) with each answer kept: the frontend reads a
    ``ti.func``'s source at every call site it inlines, 250 of them in a 2D engine's step
    kernel, and wrapping their lines anew took 0.13 s of the 1.0 s it spent. Everything else
    is the module's own."""

    def __init__(self):
        self._filled, self._dedented = {}, {}

    def fill(self, text, **kwargs):
        key = (text, tuple(sorted(kwargs.items())))
        if key not in self._filled:
            self._filled[key] = textwrap.fill(text, **kwargs)
        return self._filled[key]

    def dedent(self, text):
        if text not in self._dedented:
            self._dedented[text] = textwrap.dedent(text)
        return self._dedented[text]

    def __getattr__(self, name):
        return getattr(textwrap, name)
