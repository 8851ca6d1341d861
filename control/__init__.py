"""feeddrive.control"""
