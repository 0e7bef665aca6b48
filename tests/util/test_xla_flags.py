"""The CLI's CPU defaults in XLA_FLAGS: one device per core, 512-bit vectors on AVX-512,
and a value the user set left alone."""

from hovercraft_jax.util.xla_flags import (
    DEVICE_FLAG,
    VECTOR_FLAG,
    cpu_has_avx512,
    cpu_xla_flags,
    flag_value,
    set_flag,
    vector_width,
)

ZEN4 = "processor\t: 0\nflags\t\t: fpu sse2 avx avx2 fma avx512f avx512dq avx512vl\n\nprocessor\t: 1\n"
AVX2 = "processor\t: 0\nflags\t\t: fpu sse2 avx avx2 fma\nbugs\t\t: avx512f_like\n"


def test_avx512_is_read_from_the_flags_line_only():
    assert cpu_has_avx512(ZEN4)
    assert not cpu_has_avx512(AVX2)  # the word on another line, or as part of a word, is not the flag
    assert not cpu_has_avx512("flags : avx512fx avx2\n")
    assert not cpu_has_avx512("")


def test_defaults_added_to_empty_flags():
    assert cpu_xla_flags("", cpu_devices="", cpu_count=2, avx512=True) == f"{DEVICE_FLAG}=2 {VECTOR_FLAG}=512"
    assert cpu_xla_flags("", cpu_devices="", cpu_count=2, avx512=False) == f"{DEVICE_FLAG}=2"
    assert cpu_xla_flags("", cpu_devices="", cpu_count=1, avx512=False) == ""  # one core: no forced devices


def test_hovercraft_cpu_devices_chooses_the_count_and_bad_values_fall_back():
    assert cpu_xla_flags("", cpu_devices="3", cpu_count=2, avx512=False) == f"{DEVICE_FLAG}=3"
    assert cpu_xla_flags("", cpu_devices="1", cpu_count=8, avx512=True) == f"{VECTOR_FLAG}=512"
    for bad in ("0", "-2", "two", " "):
        assert cpu_xla_flags("", cpu_devices=bad, cpu_count=4, avx512=False) == f"{DEVICE_FLAG}=4", bad


def test_user_values_are_kept():
    mine = f"--xla_dump_to=/tmp/d {DEVICE_FLAG}=5 {VECTOR_FLAG}=256"
    assert cpu_xla_flags(mine, cpu_devices="2", cpu_count=2, avx512=True) == mine
    assert cpu_xla_flags(f"{VECTOR_FLAG}=256", cpu_devices="", cpu_count=2, avx512=True) == (
        f"{VECTOR_FLAG}=256 {DEVICE_FLAG}=2"
    )
    assert cpu_xla_flags(f"{DEVICE_FLAG}=1", cpu_devices="", cpu_count=2, avx512=True) == (
        f"{DEVICE_FLAG}=1 {VECTOR_FLAG}=512"
    )


def test_vector_width_reads_the_last_value():
    assert vector_width("") is None and vector_width(f"{DEVICE_FLAG}=2") is None
    assert vector_width(f"{DEVICE_FLAG}=2 {VECTOR_FLAG}=512") == 512
    assert vector_width(f"{VECTOR_FLAG}=512 {VECTOR_FLAG}=256") == 256
    assert vector_width(f"{VECTOR_FLAG}=wide") is None


def test_set_flag_replaces_every_earlier_setting_and_flag_value_reads_it_back():
    flags = f"{VECTOR_FLAG}=256 --xla_dump_to=/d {VECTOR_FLAG}=128"
    assert flag_value(flags, VECTOR_FLAG) == "128" and flag_value(flags, DEVICE_FLAG) is None
    assert set_flag(flags, VECTOR_FLAG, 512) == f"--xla_dump_to=/d {VECTOR_FLAG}=512"
    assert set_flag("", DEVICE_FLAG, 2) == f"{DEVICE_FLAG}=2"
    # a flag that merely starts with another's name is another flag
    assert flag_value(f"{VECTOR_FLAG}_other=1", VECTOR_FLAG) is None
