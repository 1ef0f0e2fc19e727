//! Joint subcarrier and power allocation (MODEL.md §5, paper Algorithms 2–4).
