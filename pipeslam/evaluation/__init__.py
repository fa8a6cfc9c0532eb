"""pipeslam.evaluation"""
