"""The command line's fixed mmap threshold (zmp_analysis.cli.malloc)."""

import platform
import sys

import pytest

from zmp_analysis.cli.malloc import fix_mmap_threshold

GLIBC = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"


@pytest.mark.skipif(not GLIBC, reason="mallopt's M_MMAP_THRESHOLD is glibc's")
def test_threshold_is_set_on_glibc():
    # mallopt returns 1 on success: a wrong signature or option number gives 0 (False).
    assert fix_mmap_threshold() is True
    assert fix_mmap_threshold() is True  # setting it again is harmless


@pytest.mark.skipif(GLIBC, reason="elsewhere than glibc nothing is done")
def test_nothing_is_done_elsewhere():
    assert isinstance(fix_mmap_threshold(), bool)
