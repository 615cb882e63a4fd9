"""Analysis: load results with pandas, normalize, aggregate, the paper's figures and the report (the analysis issue fills this)."""
