"""Outputs of a run: probes CSV, VTU/PVD for ParaView, PNG snapshots, summary JSON."""
