"""Writes src/vecmath/sincos_table.rs: the table of sin and cos at multiples of 1/128 that glibc's
double `sin` and `cos` look up, read from the libm installed here.

mfea-rl's vectorised sin/cos reproduce glibc's bit for bit, so they need glibc's own table, not a
recomputed one: glibc's low parts were computed to about 110 bits and 18 of them differ from the
correctly rounded split by 1 to 39 units of their last place. This script reads the table out of
libm.so (its address from the debug symbols of Debian's libc6-dbg), checks every entry against its
definition computed with mpmath (high parts equal; high + low within 2^-100 of the true value),
and writes the Rust source.

    apt-get install libc6-dbg && pip install mpmath
    python3 analysis/glibc_sincos_table.py            # rewrites src/vecmath/sincos_table.rs
"""

import pathlib
import struct
import subprocess
import sys

import mpmath

LIBM = "/usr/lib/x86_64-linux-gnu/libm.so.6"
OUT = pathlib.Path(__file__).resolve().parent.parent / "src" / "vecmath" / "sincos_table.rs"
ENTRIES = 110


def debug_file(lib):
    notes = subprocess.run(["readelf", "-n", lib], capture_output=True, text=True, check=True).stdout
    build_id = next(line.split()[-1] for line in notes.splitlines() if "Build ID" in line)
    return f"/usr/lib/debug/.build-id/{build_id[:2]}/{build_id[2:]}.debug"


def symbol_address(debug, name):
    for line in subprocess.run(["nm", debug], capture_output=True, text=True, check=True).stdout.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16)
    sys.exit(f"{name} not found in {debug}: is libc6-dbg installed for this libm?")


def file_offset(lib, address):
    headers = subprocess.run(["readelf", "-lW", lib], capture_output=True, text=True, check=True).stdout
    for line in headers.splitlines():
        parts = line.split()
        if parts and parts[0] == "LOAD":
            offset, vaddr, filesz = int(parts[1], 16), int(parts[2], 16), int(parts[4], 16)
            if vaddr <= address < vaddr + filesz:
                return offset + address - vaddr
    sys.exit(f"address {address:#x} is not in a loaded segment of {lib}")


def main():
    data = pathlib.Path(LIBM).read_bytes()
    start = file_offset(LIBM, symbol_address(debug_file(LIBM), "__sincostab"))
    table = struct.unpack(f"<{4 * ENTRIES}d", data[start : start + 32 * ENTRIES])
    mpmath.mp.prec = 300
    for i in range(ENTRIES):
        x = mpmath.mpf(i) / 128
        sn, ssn, cs, ccs = table[4 * i : 4 * i + 4]
        for hi, lo, exact in ((sn, ssn, mpmath.sin(x)), (cs, ccs, mpmath.cos(x))):
            assert hi == float(exact), f"entry {i}: high part {hi!r} is not sin/cos({i}/128) rounded"
            if exact != 0:
                assert abs((mpmath.mpf(hi) + lo - exact) / exact) < mpmath.mpf(2) ** -100, f"entry {i}"
    rows = []
    for i in range(ENTRIES):
        values = ", ".join(f"0x{struct.unpack('<Q', struct.pack('<d', v))[0]:016x}" for v in table[4 * i : 4 * i + 4])
        rows.append(f"    {values}, // {i}/128")
    OUT.write_text(
        "//! glibc's table of `sin` and `cos` at `i / 128` (high and low parts: `sn, ssn, cs, ccs` per\n"
        "//! entry), as binary64 bits, read from the installed libm by `analysis/glibc_sincos_table.py`\n"
        "//! (which checks each entry against its definition). Generated: do not edit.\n\n"
        f"pub(super) const SINCOS_TABLE: [u64; {4 * ENTRIES}] = [\n" + "\n".join(rows) + "\n];\n"
    )
    print(f"wrote {OUT}: {ENTRIES} entries, each within 2^-100 of its definition")


if __name__ == "__main__":
    main()
