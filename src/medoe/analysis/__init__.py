"""Reading results: Chainball equilibria and Table 1 (``equilibrium``), Overcooked forgetting
(``forgetting``), the report and claims ledger (``report``). Above ``curriculum``; below ``studies``."""
