"""LZF (liblzf's format), the compression of PCD ``DATA binary_compressed``.

A stream is a sequence of tokens. A control byte c < 32 starts a literal run of c + 1 bytes; a
larger one is a back reference: length (c >> 5) + 2 (when c >> 5 == 7 another byte adds to the
length) and distance ((c & 31) << 8 | next byte) + 1 back into what was already produced; the
copy may overlap its own output (runs). Plain Python: fine for test data and moderate clouds.
"""
from __future__ import annotations

MAX_LITERAL = 32
MAX_OFFSET = 8192            # 13 bits of distance - 1
MAX_MATCH = 7 + 255 + 2      # longest back reference


class LZFError(ValueError):
    pass


def lzf_decompress(data: bytes, expected_size: int) -> bytes:
    """Decode an LZF stream; raise LZFError when it is corrupt or its size is not `expected_size`."""
    src = memoryview(bytes(data))
    out = bytearray()
    ip, n = 0, len(src)
    while ip < n:
        ctrl = src[ip]
        ip += 1
        if ctrl < 32:
            length = ctrl + 1
            if ip + length > n:
                raise LZFError(f"LZF literal run of {length} bytes at input byte {ip - 1} runs past the end")
            out += src[ip:ip + length]
            ip += length
            continue
        length = ctrl >> 5
        if length == 7:
            if ip >= n:
                raise LZFError("LZF back reference truncated (length byte missing)")
            length += src[ip]
            ip += 1
        if ip >= n:
            raise LZFError("LZF back reference truncated (distance byte missing)")
        ref = len(out) - (((ctrl & 0x1F) << 8) | src[ip]) - 1
        ip += 1
        length += 2
        if ref < 0:
            raise LZFError(f"LZF back reference before the start of the output (at output byte {len(out)})")
        if ref + length <= len(out):
            out += out[ref:ref + length]
        else:                                   # overlapping copy: repeat the period
            period = out[ref:]
            reps, rest = divmod(length, len(period))
            out += period * reps + period[:rest]
        if len(out) > expected_size:
            break
    if len(out) != expected_size:
        raise LZFError(f"LZF data decodes to {len(out)} bytes, the header says {expected_size}")
    return bytes(out)


def lzf_compress(data: bytes) -> bytes:
    """Encode with a greedy 3-byte hash match (always valid LZF, not as tight as liblzf)."""
    data = bytes(data)
    n = len(data)
    out = bytearray()
    last: dict[bytes, int] = {}
    lit_start = ip = 0

    def flush_literals(end: int) -> None:
        s = lit_start
        while s < end:
            k = min(MAX_LITERAL, end - s)
            out.append(k - 1)
            out.extend(data[s:s + k])
            s += k

    while ip + 2 < n:
        key = data[ip:ip + 3]
        ref = last.get(key)
        last[key] = ip
        if ref is None or ip - ref > MAX_OFFSET:
            ip += 1
            continue
        limit = min(MAX_MATCH, n - ip)
        length = 3
        while length < limit and data[ref + length] == data[ip + length]:
            length += 1
        flush_literals(ip)
        off = ip - ref - 1
        code = length - 2
        if code < 7:
            out.append((code << 5) | (off >> 8))
        else:
            out.append((7 << 5) | (off >> 8))
            out.append(code - 7)
        out.append(off & 0xFF)
        for p in range(ip + 1, min(ip + length, n - 2)):   # let later data match inside this run
            last[data[p:p + 3]] = p
        ip += length
        lit_start = ip
    flush_literals(n)
    return bytes(out)
