"""feeddrive.studies"""
