"""Surface EMG processing: filters, envelopes, summaries and comparisons (seed 000)."""
