"""pipeslam.report"""
