"""The refactor check's comparison (taichi_dem.bench.same_code): LLVM's numbered names are made
alike, constants and instructions are not. No compile here (the tool itself compiles two trees,
about 40 s: docs/PERFORMANCE.md)."""

from taichi_dem.bench.same_code import compare, normalised

BASE = """define void @kernel_abcdef0123456789(i8* %0) {
  %getch.i878 = getelementptr i8, i8* %0, i64 208556
  %1 = fadd double %a, 1.000000e+00, !dbg !12
  br label %after_if6.loopexit3409
}"""


def test_names_are_made_alike_and_constants_kept():
    renamed = (BASE.replace("i878", "i884").replace("3409", "3415").replace("!12", "!14")
               .replace("0123456789", "9876543210"))
    assert normalised(BASE) == normalised(renamed)
    assert compare([BASE], [renamed]) == []
    for changed in (BASE.replace("208556", "208564"), BASE.replace("fadd", "fsub"),
                    BASE.replace("1.000000e+00", "2.000000e+00")):
        assert normalised(BASE) != normalised(changed)
        assert compare([BASE], [changed]) == ["kernel 0: line 2 differs (5 against 5 lines)"
                                              if "208564" in changed else
                                              "kernel 0: line 3 differs (5 against 5 lines)"]


def test_a_kernel_more_or_less_is_a_difference():
    assert compare([BASE], [BASE, BASE]) == ["1 kernels at the base, 2 here"]
