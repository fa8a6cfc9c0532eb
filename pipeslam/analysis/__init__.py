"""pipeslam.analysis"""
