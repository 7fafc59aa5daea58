"""``pow`` on a batch of independent blocks, each block's result bit-identical to the same
block's ``pow`` computed alone.

Why it is needed. torch's elementwise loop on a contiguous tensor of n elements runs vector
code on the first ``n - n % SIMD_BLOCK`` elements (whole steps of two vectors) and scalar
code on the rest, and for ``pow`` of a tensor (to a scalar or a tensor power) the two differ
in the last bit (measured on AVX-512; log, log2 and exp take vector code for the tail too,
and showed no difference). So blocks stacked into one tensor, each of a length that is not a
multiple of ``SIMD_BLOCK``, would see some of their tail elements computed by vector code:
not what the block alone computes. Here every block's whole vector steps are computed
together (vector code, as alone) and every block's tail together through a strided view,
which torch's loop always takes element by element (scalar code, as alone). One thread only:
a multi-threaded op splits a tensor at chunk boundaries of its own. Where the vector width
is not known, block by block.

Batches of runs use it (``rl_uav.envs.runs``, ``rl_uav.learners.iql_runs``): R runs' slots
as one computation, each run's bits its separate run's.
"""

from __future__ import annotations

import torch

_VECTOR_BYTES = {"AVX512": 64, "AVX2": 32}.get(torch.backends.cpu.get_cpu_capability())


def simd_block(dtype: torch.dtype = torch.float32) -> int | None:
    """Elements of ``dtype`` that torch's vectorised elementwise loop takes per step (two
    vectors) on this CPU; None where the width is not known (then compute block by block)."""
    if _VECTOR_BYTES is None:
        return None
    return 2 * _VECTOR_BYTES // torch.empty((), dtype=dtype).element_size()


#: floats per step of the vectorised loop on this CPU (None: unknown)
SIMD_BLOCK = simd_block(torch.float32)


def exact_by_blocks() -> bool:
    """Whether :func:`pow_by_blocks` reproduces each block alone here: one thread, a known vector width."""
    return torch.get_num_threads() == 1 and SIMD_BLOCK is not None


def _scalar_code(x: torch.Tensor) -> torch.Tensor:
    """``x`` (1-D) as a view of stride 2: torch's loop takes a non-contiguous operand element by element."""
    return torch.stack((x, x), -1)[:, 0]


def pow_by_blocks(x: torch.Tensor, exponent: float, blocks: int) -> torch.Tensor:
    """``x.pow(exponent)`` where ``x`` (contiguous) is ``blocks`` equal blocks along its first
    dimension, each block's result the bits of that block's own ``pow`` (see above)."""
    block = simd_block(x.dtype)
    n = x.numel() // blocks if blocks > 0 else 0
    if blocks <= 1 or n % (block or 1) == 0:
        return x.pow(exponent)
    rows = x.reshape(blocks, n)
    if block is None:  # the width unknown: block by block
        return torch.cat([row.pow(exponent) for row in rows]).view_as(x)
    head = n - n % block
    out = torch.empty_like(rows)
    if head:
        out[:, :head] = rows[:, :head].pow(exponent)  # rows of whole steps (row stride n != head: not merged)
    out[:, head:] = _scalar_code(rows[:, head:].reshape(-1)).pow(exponent).view(blocks, n - head)
    return out.view_as(x)


def pow_by_segments(base, exponent, lengths: torch.Tensor | None) -> torch.Tensor:
    """``base ** exponent`` (each a 1-D tensor or a number, at least one a tensor) made of
    consecutive segments of ``lengths`` elements, each segment's result the bits of that
    segment's own ``pow`` (see above; ``lengths`` None: one segment, a plain ``pow``)."""
    like = base if isinstance(base, torch.Tensor) else exponent
    block = simd_block(like.dtype)
    if lengths is None or lengths.numel() <= 1 or not bool((lengths % (block or 1)).any()):
        return torch.pow(base, exponent)
    if block is None:  # the width unknown: segment by segment
        split = lengths.tolist()
        pieces = [x.split(split) if isinstance(x, torch.Tensor) else [x] * len(split) for x in (base, exponent)]
        return torch.cat([torch.pow(b, e) for b, e in zip(*pieces)])
    tail = lengths % block
    segment = torch.repeat_interleave(torch.arange(lengths.numel()), lengths)
    position = torch.arange(like.numel()) - (lengths.cumsum(0) - lengths)[segment]
    in_tail = position >= (lengths - tail)[segment]

    def part(x, where, scalar_code=False):
        if not isinstance(x, torch.Tensor):
            return x
        return _scalar_code(x[where]) if scalar_code else x[where]

    out = torch.empty_like(like)
    out[~in_tail] = torch.pow(part(base, ~in_tail), part(exponent, ~in_tail))  # every segment's whole steps, back to back
    out[in_tail] = torch.pow(part(base, in_tail, True), part(exponent, in_tail, True))
    return out
