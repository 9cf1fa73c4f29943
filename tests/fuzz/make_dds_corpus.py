#!/usr/bin/python3
"""Writes the seed corpus of tests/fuzz/dds_sample_fuzz.cpp: one valid and a few broken samples per topic
type, serialized by hand in CDR little endian (XCDR1 'CDR_LE' encapsulation 00 01 00 00, primitives aligned
to their size relative to the body start, sequences as a u32 length then the elements). The first byte of
every file chooses the type as the fuzz target does: 0 ActuatorCommand, 1 ActuatorState, 2 StateEstimate,
3 SensorFrame, 4 ModelInfo, 5 FaultCommand. Run it again after a change of idl/hil_types.idl.

    tests/fuzz/make_dds_corpus.py tests/fuzz/corpus/dds_sample
"""
import struct
import sys
from pathlib import Path


class Cdr:
    def __init__(self):
        self.b = bytearray()

    def align(self, n):
        self.b += b"\0" * ((-len(self.b)) % n)

    def prim(self, fmt, v):
        size = struct.calcsize("<" + fmt)
        self.align(size)
        self.b += struct.pack("<" + fmt, v)
        return self

    def u8(self, v): return self.prim("B", v)
    def u32(self, v): return self.prim("I", v)
    def u64(self, v): return self.prim("Q", v)
    def f64(self, v): return self.prim("d", v)

    def seq(self, fmt, values):
        self.u32(len(values))
        for v in values:
            self.prim(fmt, v)
        return self

    def string(self, s):
        data = s.encode() + b"\0"
        self.u32(len(data))
        self.b += data
        return self

    def strings(self, ss):
        self.u32(len(ss))
        for s in ss:
            self.string(s)
        return self

    def payload(self, which):
        return bytes([which]) + b"\x00\x01\x00\x00" + bytes(self.b)


def samples():
    n, m, s = 304, 28, 72
    nan = float("nan")
    yield "command-valid", Cdr().u64(10_000_000).u64(1).seq("d", [1e4] * m).u64(30_000_000).seq("d", []).u64(0).payload(0)
    yield "command-over-limit", Cdr().u64(0).u64(2).seq("d", [2e5] + [0.0] * (m - 1)).u64(20_000_000).seq("d", []).u64(0).payload(0)
    yield "command-nan", Cdr().u64(0).u64(3).seq("d", [nan] * m).u64(20_000_000).seq("d", []).u64(0).payload(0)
    yield "command-expired", Cdr().u64(50).u64(4).seq("d", [0.0] * m).u64(10).seq("d", []).u64(0).payload(0)
    yield "command-short", Cdr().u64(0).u64(5).seq("d", [0.0] * 3).u64(10).seq("d", []).u64(0).payload(0)
    yield "command-plan-valid", (Cdr().u64(10_000_000).u64(7).seq("d", [1e4] * m).u64(30_000_000)
                                 .seq("d", [2e4] * m + [-3e4] * m).u64(10_000_000).payload(0))
    yield "command-plan-partial", (Cdr().u64(10_000_000).u64(8).seq("d", [1e4] * m).u64(30_000_000)
                                   .seq("d", [0.0] * (m + 1)).u64(10_000_000).payload(0))
    yield "command-plan-no-step", (Cdr().u64(10_000_000).u64(9).seq("d", [1e4] * m).u64(30_000_000)
                                   .seq("d", [0.0] * m).u64(0).payload(0))
    yield "command-huge-length", Cdr().u64(0).u64(6).u32(0xFFFFFFF0).payload(0)
    yield "state-valid", (Cdr().u64(0).u64(0).seq("d", [0.0] * m).seq("d", [0.01] * m)
                          .seq("B", [1] * m).payload(1))
    yield "state-bad-status", (Cdr().u64(0).u64(0).seq("d", [0.0] * m).seq("d", [0.0] * m)
                               .seq("B", [0x3F] * m).payload(1))
    yield "estimate-valid", (Cdr().u64(0).u64(0).seq("d", [1e-3] * n).seq("d", [1e-4] * n).f64(0.5)
                             .u32(1200).string("mhe").payload(2))
    yield "estimate-negative-std", (Cdr().u64(0).u64(0).seq("d", [0.0] * n).seq("d", [-1.0] * n).f64(0.0)
                                    .u32(0).string("kf").payload(2))
    yield "frame-valid", Cdr().u64(0).u64(0).seq("d", [1e-3] * s).seq("B", [1] * s).payload(3)
    yield "frame-invalid-nan", Cdr().u64(0).u64(0).seq("d", [nan] * s).seq("B", [0] * s).payload(3)
    yield "frame-nan-flagged-good", Cdr().u64(0).u64(0).seq("d", [nan] * s).seq("B", [1] * s).payload(3)
    yield "info-valid", (Cdr().string("paper-6storey").string("ab12").string("cd34").u32(152).u32(304).u32(m)
                         .u32(2).strings([f"a{i}" for i in range(m)]).seq("d", [1e5] * m)
                         .strings(["s0", "s1"]).f64(0.01).f64(0.001).payload(4))
    yield "info-odd-state", (Cdr().string("x").string("").string("").u32(3).u32(5).u32(0).u32(0)
                             .strings([]).seq("d", []).strings([]).f64(0.01).f64(0.001).payload(4))
    yield "fault-valid", (Cdr().u64(0).string("cylinder_sim").string("stuck").seq("d", [3.0])
                          .f64(0.2).payload(5))
    yield "fault-empty-target", Cdr().u64(0).string("").string("stuck").seq("d", []).f64(0.2).payload(5)
    yield "truncated", Cdr().u64(0).payload(0)[:7]


def main():
    out = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent / "corpus" / "dds_sample")
    out.mkdir(parents=True, exist_ok=True)
    for name, data in samples():
        (out / f"{name}.cdr").write_bytes(data)
    print(f"wrote {len(list(samples()))} samples to {out}")


if __name__ == "__main__":
    main()
