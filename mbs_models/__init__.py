"""feeddrive.mbs_models"""
