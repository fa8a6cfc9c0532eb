"""pipeslam.estimation"""
