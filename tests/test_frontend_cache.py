"""The caches of Taichi's frontend (taichi_dem/engine/backend/frontend_cache.py) give the source
lines, wrapped lines and excerpts that Taichi's own functions give, for every function and node
of the engine's kernels, and leave compile errors as they were."""

import textwrap

import pytest
import taichi as ti
from taichi.lang import kernel_impl
from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext

from taichi_dem import config
from taichi_dem.engine.backend import frontend_cache
from taichi_dem.engine.simulation import Simulation


def test_every_source_and_excerpt_is_the_one_taichi_reads_and_formats(rt, monkeypatch):
    assert frontend_cache.install()
    cached = ASTTransformerContext.get_pos_info
    original = cached.__wrapped__
    cached_lines = kernel_impl.getsourcelines
    calls, reads = [], []

    def both(self, node):
        text = cached(self, node)
        assert text == original(self, node)
        calls.append(text)
        return text

    def both_lines(func):
        got = cached_lines(func)
        assert got == cached_lines.__wrapped__(func)
        reads.append(func.__code__)
        return got

    wrapped = kernel_impl.textwrap
    assert isinstance(wrapped, frontend_cache.CachedTextwrap)
    fills = []

    class Both:
        def fill(self, text, **kwargs):
            got = wrapped.fill(text, **kwargs)
            assert got == textwrap.fill(text, **kwargs)
            fills.append(text)
            return got

        def dedent(self, text):
            got = wrapped.dedent(text)
            assert got == textwrap.dedent(text)
            return got

    monkeypatch.setattr(ASTTransformerContext, "get_pos_info", both)
    monkeypatch.setattr(kernel_impl, "getsourcelines", both_lines)
    monkeypatch.setattr(kernel_impl, "textwrap", Both())
    cfg = config.preset("small").replace(packing={"n_columns": 6, "n_rows": 5},
                                         numerics={"mode": "serial"})
    sim = Simulation(cfg, rt)
    sim.advance(10)
    # the same functions again, in the kernels of a second engine: now from the cache
    Simulation(cfg, rt).advance(10)
    assert len(calls) > 1000 and len(set(calls)) < len(calls) / 2
    assert len(reads) > 100 and len(set(reads)) < len(reads) / 2
    assert len(fills) > 1000 and len(set(fills)) < len(fills) / 2


def test_a_compile_error_still_points_at_its_line(rt):
    frontend_cache.install()
    x = ti.field(ti.f64, shape=4)

    @ti.kernel
    def broken():
        for i in x:
            x[i] = undefined_name * 2.0  # noqa: F821

    for _ in range(2):  # formatted, then from the cache: the same message
        with pytest.raises(ti.TaichiNameError) as err:
            broken()
        assert "undefined_name" in str(err.value)
        assert "x[i] = undefined_name * 2.0" in str(err.value)
