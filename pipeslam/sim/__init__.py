"""pipeslam.sim"""
