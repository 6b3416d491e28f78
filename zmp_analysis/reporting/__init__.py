"""What a user reads: per-log reports, batch summaries and the paper comparison page."""
