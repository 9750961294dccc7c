r"""The one step loop: advance a run over its warm-up, then its sampling stage, for every drive.

The drive's hook (:mod:`sonine.dsmc.drive`) says what one interval is (a number of
accepted collisions, or a physical time) and how many intervals go to one compiled call;
the loop hands it slices of the stage, lets it observe every snapshot and reports progress
between calls.  Splitting a stage into calls does not change the dynamics: every interval
is one kernel call in both cases.
"""

from __future__ import annotations

__all__ = ["advance_stages"]


def advance_stages(hook, state, layout, moments, hist, progress=None) -> int:
    """Run ``layout.warm`` then ``layout.sample`` through ``hook``; returns the accepted collisions
    at the end of the warm-up.

    ``moments[k]`` (11 values) and ``hist[layout.batch_index[k]]`` receive snapshot k;
    ``progress(done_cpp, total_cpp, accepted_collisions)`` is called between calls.
    """
    warm_accepted = 0
    for steps, sampling in ((layout.warm, False), (layout.sample, True)):
        chunk = hook.chunk(steps, sampling)
        stride = hook.progress_stride(sampling)
        calls = 0
        for start in range(0, steps.size, chunk):
            end = min(start + chunk, steps.size)
            part = steps[start:end]
            if sampling:
                hook.advance(state, part, start, moments[start:end], hist, layout.batch_index[start:end])
                for k in range(start, end):
                    hook.observe(state, k)
            else:
                hook.advance(state, part, start)
            calls += 1
            if progress is not None and (calls % stride == 0 or end == steps.size):
                done = (end, 0) if not sampling else (layout.warm.size, end)
                progress(hook.done_cpp(state, layout, *done), layout.total_cpp, state.accepted)
        if not sampling:
            warm_accepted = state.accepted
    return warm_accepted
