"""The paper's claims, figures and reports."""
