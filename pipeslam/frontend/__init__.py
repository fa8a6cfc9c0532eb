"""pipeslam.frontend"""
