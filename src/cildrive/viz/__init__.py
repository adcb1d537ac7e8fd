"""What a person looks at: report tables, the paper's figure-2 plots, map drawings,
labelled frames and videos.
"""
