"""Many recordings or evaluations at once: ``handik batch track`` and ``handik sweep``.

One task per recording (:mod:`handik.batch.track`) or per point of an evaluation grid
(:mod:`handik.batch.sweep`), run by an engine (:mod:`handik.batch.engine`): Ray, started on this
machine or joined to a cluster, or without Ray one local process. Outputs are bookkept so that a
re-run skips what is complete and redoes what is not; the results end in one tidy table
(:mod:`handik.batch.table`).
"""
