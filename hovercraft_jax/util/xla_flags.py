"""The XLA:CPU flags the CLI sets by default (``XLA_FLAGS``, read once when JAX starts): forced
host devices, one per core, and 512-bit vectors on an AVX-512 CPU.  Pure functions of their
arguments; the CLI (:func:`hovercraft_jax.cli.default_cpu_flags`) applies them to the process."""

from __future__ import annotations

__all__ = ["DEVICE_FLAG", "VECTOR_FLAG", "cpu_has_avx512", "cpu_xla_flags", "flag_value", "set_flag", "vector_width"]

DEVICE_FLAG = "--xla_force_host_platform_device_count"
VECTOR_FLAG = "--xla_cpu_prefer_vector_width"


def cpu_has_avx512(cpuinfo: str | None = None) -> bool:
    """Whether the CPU has AVX-512 (the ``avx512f`` flag of Linux's ``/proc/cpuinfo``, or of
    the text ``cpuinfo``); ``False`` where that cannot be read."""
    if cpuinfo is None:
        try:
            with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
                cpuinfo = fh.read()
        except OSError:
            return False
    return any(line.startswith("flags") and "avx512f" in line.split() for line in cpuinfo.splitlines())


def cpu_xla_flags(flags: str, *, cpu_devices: str, cpu_count: int, avx512: bool) -> str:
    """``XLA_FLAGS`` with the CLI's CPU defaults added to ``flags`` (a flag the user set is
    left alone): ``cpu_devices`` (``HOVERCRAFT_CPU_DEVICES``, a positive integer, else
    ``cpu_count``) forced host devices when more than one, and on an AVX-512 CPU 512-bit
    vectors (XLA:CPU prefers 256 bits by default; the kernels' per-element arithmetic is the
    same, so results are bit-identical either way, ``tests/mc/test_sharding.py``)."""
    want = cpu_devices.strip()
    n = int(want) if want.isdigit() and int(want) >= 1 else cpu_count
    out = " ".join(flags.split())
    if flag_value(out, DEVICE_FLAG) is None and n > 1:
        out = set_flag(out, DEVICE_FLAG, n)
    if flag_value(out, VECTOR_FLAG) is None and avx512:
        out = set_flag(out, VECTOR_FLAG, 512)
    return out


def flag_value(flags: str, flag: str) -> str | None:
    """The value of ``flag`` in ``flags`` (an ``XLA_FLAGS`` value, ``--flag=value`` words); the
    last one wins, as in XLA's parser; ``None`` where it is not set."""
    value = None
    for f in flags.split():
        if f.startswith(flag + "="):
            value = f.split("=", 1)[1]
    return value


def set_flag(flags: str, flag: str, value: object) -> str:
    """``flags`` with ``flag`` set to ``value``: any earlier setting of it removed, the new one last."""
    return " ".join([f for f in flags.split() if not f.startswith(flag + "=")] + [f"{flag}={value}"])


def vector_width(flags: str) -> int | None:
    """The vector width [bits] that ``flags`` (an ``XLA_FLAGS`` value) asks XLA:CPU for; ``None``:
    XLA's default (256 bits on x86 with AVX2 or AVX-512)."""
    value = flag_value(flags, VECTOR_FLAG)
    return int(value) if value is not None and value.isdigit() else None
