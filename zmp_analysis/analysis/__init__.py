"""The analysis pipeline, the filter's cutoff and the events a report flags."""
