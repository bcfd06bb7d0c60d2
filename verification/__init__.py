"""The verification ladder and the report: one module per rung or report section."""
