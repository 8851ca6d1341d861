"""feeddrive.flatness"""
